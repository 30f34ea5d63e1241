"""The entry points' shared ``main``: Jazzy's shape (init, spin, clean shutdown), and a bad
parameter as one line on stderr with exit code 2, as the CLI does.

A stop request is a clean exit (code 0, no traceback) whenever it lands: SIGINT (Ctrl-C,
``ros2 launch``'s first signal) or SIGTERM (launch's second, ``docker stop``, systemd). rclpy
turns both into a shutdown of the context on its own thread, so the main thread learns of it
from whatever rclpy call it is in: ``ExternalShutdownException`` from the executor, but as often
an ``RCLError`` ("context is invalid") from a publisher, a timer's publish, the executor's next
wait set or, during start-up, ``create_publisher``. SIGINT's ``KeyboardInterrupt`` can then land
after the spin has already ended, in the cleanup.
"""
from __future__ import annotations

import logging
import os
import signal
import sys

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException

from epigraph_vo.errors import EpigraphError

USAGE_ERROR = 2


def run(make_node, spin, name: str, args=None) -> int:
    """``make_node()`` then ``spin(node)`` until Ctrl-C or shutdown; the process's exit code.

    A parameter that does not fit the config (a wrong type, a value out of its set, a bad
    extrinsic) ends the node before anything is built: one line on stderr, code 2, and the
    process ends there (:func:`_exit_now`). Any other exception while the context is still up
    is a failure: its traceback, and code 1.
    """
    # the core logs through `logging` (throttled warnings): show its lines beside rclpy's, and
    # only warnings from the libraries below it
    logging.basicConfig(level=logging.WARNING, format="[%(levelname)s] [%(name)s]: %(message)s")
    logging.getLogger("epigraph_vo").setLevel(logging.INFO)
    try:
        rclpy.init(args=args)
    except RuntimeError as exc:  # rcl's RCLError: arguments that do not parse
        return _usage_error(name, exc)
    node = None
    try:
        try:
            node = make_node()
            spin(node)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        except (EpigraphError, ParameterException) as exc:
            code = _usage_error(name, exc)
            if node is None:  # it failed at start-up
                _exit_now(code)
            return code
        except Exception:
            if rclpy.ok():  # the node failed while running
                raise
            # the stop request shut the context down under an rclpy call (see the module doc)
            if node is None:  # during start-up: a half-built node, torn down as _exit_now says
                _exit_now(0)
    except KeyboardInterrupt:  # SIGINT's, landing after the shutdown had already ended the spin
        pass
    finally:
        # one stop request is enough: SIGINT is ignored from here, a KeyboardInterrupt still
        # pending is dropped with it, and a second Ctrl-C does not cut the cleanup short. It is
        # bounded (the frame worker and BA are joined with timeouts), and `ros2 launch` ends a
        # process that outlives its SIGINT with SIGTERM, then SIGKILL. Inline, not a function:
        # a pending KeyboardInterrupt would be raised as that function's frame starts.
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        except KeyboardInterrupt:  # raised as the call returned: SIGINT is ignored by now
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _exit_now(code: int) -> None:
    """End the process without tearing down the middleware under a node that never ran.

    Fast DDS 2.14 can spin for ever deleting a participant while a discovery callback is in
    flight (``rcl_node_fini`` -> ``DomainParticipant::set_listener``; eProsima/Fast-DDS#6513),
    and a node that fails at start-up is destroyed exactly then, as its discovery begins: now
    and then (once in CI, once in ~150 nodes started nine at once) a bad-parameter ``vo_node``
    printed its error and never exited. Nothing is written yet, so nothing is lost; the
    operating system frees the sockets and memory.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(code)


def _usage_error(name: str, exc: Exception) -> int:
    text = " ".join(str(exc).split()) or type(exc).__name__
    print(f"{name}: error: {text}", file=sys.stderr)
    return USAGE_ERROR
