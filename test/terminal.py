"""Children that a test interrupts with SIGINT, started as from a foreground terminal."""
import signal


def sigint_at_default() -> None:
    """``preexec_fn``: SIGINT at its default disposition in the child, whatever the test runner
    inherited. A shell without job control starts a background job with SIGINT ignored, and a
    Python started so keeps ignoring it (rightly: that is how ``nohup`` and ``cmd &`` protect a
    job from the terminal's Ctrl-C), so a suite run as ``make test &`` would see no Ctrl-C."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)
