"""core.vector.StepCodec: a worker's usual step answer through the pipe as its arrays' bytes."""

import pickle

import numpy as np

from fo_envs.core.batched import ColumnInfos
from fo_envs.core.vector import StepCodec


def _answer(n=3, seed=0, extra=False):
    rng = np.random.default_rng(seed)
    leaves = [(("time",), rng.normal(size=n)),
              (("diverged",), rng.normal(size=n) > 0),
              (("reward_terms", "tracking"), rng.normal(size=n)),
              (("reward_terms", "_tracking"), np.array([True, False, True][:n])),
              (("contact_force",), rng.normal(size=(n, 3))),
              (("steps",), np.arange(n, dtype=np.int64))]
    if extra:
        leaves.append((("extra",), rng.normal(size=(n, 2)).astype(np.float32)))
    obs = rng.normal(size=(n, 5)).astype(np.float32)  # 60 bytes: the next array starts padded
    return (obs, rng.normal(size=n), np.zeros(n, dtype=bool), np.array([False, True, False][:n]),
            ColumnInfos(n, leaves))


def _equal(a, b):
    assert len(a) == len(b) == 5
    for x, y in zip(a[:4], b[:4], strict=True):
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y)
    assert a[4].n == b[4].n and a[4].paths == b[4].paths
    for x, y in zip(a[4].arrays, b[4].arrays, strict=True):
        assert x.dtype == y.dtype and x.shape == y.shape and np.array_equal(x, y)


def _through_pipe(worker: StepCodec, parent: StepCodec, answer):
    return parent.decode(pickle.loads(pickle.dumps(worker.encode(answer))))


def test_round_trip_gives_the_same_arrays_and_sends_the_layout_once():
    worker, parent = StepCodec(), StepCodec()
    first, second = _answer(seed=0), _answer(seed=1)
    message = worker.encode(first)
    assert message[1] is not None  # the first answer carries its layout
    _equal(parent.decode(pickle.loads(pickle.dumps(message))), first)
    message = worker.encode(second)
    assert message[1] is None  # the same layout: only the bytes
    decoded = parent.decode(pickle.loads(pickle.dumps(message)))
    _equal(decoded, second)
    for a in (*decoded[:4], *decoded[4].arrays):  # writable, and each at an 8-byte offset
        assert a.flags.writeable and a.flags.aligned


def test_a_new_layout_is_sent_again():
    worker, parent = StepCodec(), StepCodec()
    _equal(_through_pipe(worker, parent, _answer()), _answer())
    changed = _answer(extra=True)  # one leaf more: its layout goes with it, then the bytes alone
    message = worker.encode(changed)
    assert message[1] is not None
    _equal(parent.decode(pickle.loads(pickle.dumps(message))), changed)
    assert worker.encode(_answer(seed=3, extra=True))[1] is None
    assert worker.encode(_answer(seed=4))[1] is not None  # and back


def test_other_answers_pass_as_they_are():
    codec = StepCodec()
    ending = (np.zeros((2, 3)), np.zeros(2), np.ones(2, bool), np.zeros(2, bool), [{"a": 1}, {"b": 2}])
    assert codec.encode(ending) is ending  # an episode's end: each env's own info dicts
    obj = _answer()
    obj[4].arrays[0] = np.array([None, 1, "x"], dtype=object)
    assert codec.encode(obj) is obj  # an object leaf is pickled
    assert codec.decode(ending) is ending


def test_actions_travel_as_their_bytes():
    a = np.random.default_rng(0).normal(size=(3, 2)).astype(np.float32)
    packed = StepCodec.pack_actions((a,))
    assert isinstance(packed[2], bytes)
    (back,) = StepCodec.unpack_actions(pickle.loads(pickle.dumps(packed)))
    assert back.dtype == a.dtype and back.shape == a.shape and np.array_equal(back, a)
    assert back.flags.writeable
    objects = (np.array([None, 1], dtype=object),)
    assert StepCodec.pack_actions(objects) is objects and StepCodec.unpack_actions(objects) is objects
