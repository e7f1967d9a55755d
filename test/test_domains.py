"""Claims on ROS domain ids (ftc_contracts.ros.domains): one holder per id on the machine."""
import os
import subprocess
import sys
import time

from ftc_contracts.ros.domains import claim_domain, first_free

#: a kind of this test run's own, so that no other run's claims (a bring-up's, another
#: test session's) meet these
KIND = f'test-{os.getpid()}'


def test_a_claimed_id_is_refused_until_released_and_kinds_are_apart():
    with claim_domain(230, KIND) as claim:
        assert claim.domain == 230
        assert claim_domain(230, KIND) is None           # this process or another: held
        other = claim_domain(230, KIND + '-other')       # another user of the same id
        assert other is not None
        other.release()
        with first_free([230, 231], KIND) as free:
            assert free.domain == 231
    again = claim_domain(230, KIND)
    assert again is not None
    again.release()


def test_a_claim_handed_to_a_child_holds_until_the_child_has_exited():
    # a bring-up killed before its nodes had stopped gave its domain to the next run
    claim = claim_domain(229, KIND)
    child = subprocess.Popen([sys.executable, '-c', 'import sys; sys.stdin.read()'],
                             stdin=subprocess.PIPE, pass_fds=(claim.fileno(),))
    claim.release()
    try:
        assert claim_domain(229, KIND) is None           # the child holds it still
    finally:
        child.communicate(b'')
    end = time.monotonic() + 10.0
    while (free := claim_domain(229, KIND)) is None and time.monotonic() < end:
        time.sleep(0.05)
    assert free is not None
    free.release()
