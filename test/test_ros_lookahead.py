"""Under `latest`, an image is described ahead only where it is likely the one the worker takes
(epigraph_vo.ros.lookahead): the decision from the camera's period and the worker's time per image."""
from epigraph_vo.ros.lookahead import Lookahead


def test_a_camera_three_times_faster_than_the_node_has_only_its_last_image_before_the_worker_frees_described():
    look = Lookahead()
    for i in range(10):  # a 30 Hz camera and a worker that takes 110 ms an image
        look.arrived(i / 30)
    look.started(0.0)
    look.finished(0.11)
    look.started(1.0)  # the worker takes an image at t = 1.0 s and is free at about 1.11 s
    worth = [look.worth_describing(1.0 + k / 30) for k in range(1, 4)]
    assert worth == [False, False, True]  # after 1.033 and 1.067 a newer image comes before 1.11


def test_a_slower_camera_has_every_image_described_and_an_idle_worker_or_no_history_too():
    look = Lookahead()
    assert look.worth_describing(0.0)  # nothing known yet
    for i in range(5):  # 10 Hz, and a worker that takes 80 ms
        look.arrived(i / 10)
        look.started(i / 10)
        look.finished(i / 10 + 0.08)
    assert look.worth_describing(0.55)  # idle
    look.started(0.6)
    assert look.worth_describing(0.61)  # the next image (0.71) comes after the worker is free (0.68)
