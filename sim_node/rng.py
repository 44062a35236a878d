"""Counter-based random numbers for the per-step exogenous draws.

`uniform(seed, stream, step, index)` is a pure function (SplitMix64 finaliser over the four keys),
so the spread number of hotspot k at step t, a UAV's failure draw and the wind are fixed by the seed
alone: drawn for every slot at every step whether or not it is used, never depending on the policy,
and identical in a batch of one or of 64. Hand-written because numpy's generators cannot be called
per element from the numba step kernel without storing every draw up front.
"""

from numba import njit, uint64

STREAM_SPREAD = 2
STREAM_FAILURE = 3
STREAM_WIND = 4
STREAM_WIND_DIR = 5

_GOLDEN = uint64(0x9E3779B97F4A7C15)
_M1 = uint64(0xBF58476D1CE4E5B9)
_M2 = uint64(0x94D049BB133111EB)


@njit(cache=True)
def _mix(z):
    z = (z ^ (z >> uint64(30))) * _M1
    z = (z ^ (z >> uint64(27))) * _M2
    return z ^ (z >> uint64(31))


@njit(cache=True)
def uniform(seed, stream, step, index):
    """A float in [0, 1) determined only by the four integer keys."""
    h = _mix(uint64(seed) + _GOLDEN)
    h = _mix(h ^ (uint64(stream) * _GOLDEN))
    h = _mix(h ^ (uint64(step) + _GOLDEN * uint64(3)))
    h = _mix(h ^ (uint64(index) + _GOLDEN * uint64(7)))
    return (h >> uint64(11)) * (1.0 / 9007199254740992.0)
