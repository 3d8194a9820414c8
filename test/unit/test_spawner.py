"""The bringup's spawner: a lost lifecycle answer is recovered through get_state."""

from types import SimpleNamespace

from cnf_fuzzy_ros.orchestration.bringup import RunFailed, Spawner
import pytest


class Future:
    def __init__(self, result=None):
        self._result = result

    def done(self):
        return self._result is not None

    def result(self):
        return self._result


class FakeClient:
    """Answers change_state as ``answers`` say (None: the answer is lost), get_state ``state``."""

    def __init__(self, answers, state):
        self.answers, self.state_label, self.sent, self.removed = list(answers), state, [], []
        self.change = SimpleNamespace(remove_pending_request=self.removed.append)
        self.get = SimpleNamespace(remove_pending_request=self.removed.append)

    def ready(self):
        return True

    def request(self, label):
        self.sent.append(label)
        answer = self.answers.pop(0)
        return Future(None if answer is None else SimpleNamespace(success=answer))

    def state(self):
        self.sent.append('get_state')
        return Future(SimpleNamespace(current_state=SimpleNamespace(label=self.state_label)))


def _run(spawner, until=30.0, step=0.5):
    now = 0.0
    while not spawner.active and now < until:
        spawner.poll(now)
        now += step
    return now


def test_answers_that_come_configure_then_activate():
    client = FakeClient([True, True], 'active')
    spawner = Spawner(client, answer_s=5.0)
    _run(spawner)
    assert spawner.active and client.sent == ['configure', 'activate']


def test_a_lost_configure_answer_is_read_from_the_state_and_activate_follows():
    client = FakeClient([None, True], 'inactive')      # configure ran, its answer was lost
    spawner = Spawner(client, answer_s=5.0)
    elapsed = _run(spawner)
    assert spawner.active and client.sent == ['configure', 'get_state', 'activate']
    assert len(client.removed) == 1 and elapsed > 5.0   # after answer_s, not before


def test_a_lost_request_is_sent_again_when_the_state_has_not_moved():
    client = FakeClient([None, True, True], 'unconfigured')
    spawner = Spawner(client, answer_s=2.0)
    _run(spawner)
    assert spawner.active and client.sent == ['configure', 'get_state', 'configure', 'activate']


def test_a_node_in_an_unexpected_state_fails_the_run():
    spawner = Spawner(FakeClient([None], 'finalized'), answer_s=1.0)
    with pytest.raises(RunFailed, match='finalized'):
        _run(spawner)
