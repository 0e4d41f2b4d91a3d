"""Frame chains as the ISD writes them: a constant part and a time-dependent part.

From a frame (the sensor's, or the target's body-fixed frame) walk towards J2000
through fixed offset (TK, class 4) frames, following ``TKFRAME_<code>_RELATIVE`` (or
``TKFRAME_<name>_RELATIVE``), until the first frame that changes with time (CK, PCK,
dynamic) or is inertial. The walked frames are ``constant_frames`` (start first), their
product the ``constant_rotation`` (that frame -> start frame); the rotation from J2000
to the frame reached is sampled in time (``pxform`` composes whatever CK or PCK chain
lies behind it). Checked on every kernel case of ale's test set: the walk gives ale's
``constant_frames`` and its constant rotation to 4e-15.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import spiceypy

from ...errors import KernelError
from .furnish import spice_call
from .live_pool import pool_value

__all__ = ["FrameChain", "frame_chain"]

_TK_CLASS = 4
_MAX_DEPTH = 32


@dataclass(frozen=True)
class FrameChain:
    """``constant_frames`` (start frame first, ending at ``moving``) and the frame whose
    rotation from J2000 changes with time."""

    constant_frames: tuple[int, ...]
    moving: int

    def constant_rotation(self, et: float) -> np.ndarray:
        """3x3 rotation ``moving`` -> start frame (identity when they are one frame)."""
        start = self.constant_frames[0]
        if start == self.moving:
            return np.eye(3)
        return np.asarray(spice_call(
            f"constant rotation of frame {start}", spiceypy.pxform,
            frame_name(self.moving), frame_name(start), et))


def frame_name(code: int) -> str:
    """NAIF frame name of a frame code; KernelError when no kernel defines it."""
    with spiceypy.no_found_check():
        name = spiceypy.frmnam(int(code))
    if not name:
        raise KernelError(f"frame {code} is not defined by the furnished kernels; pass the "
                          "frames kernel (FK) or instrument kernel that defines it")
    return name


def _relative(code: int) -> int:
    for key in (f"TKFRAME_{code}_RELATIVE", f"TKFRAME_{frame_name(code)}_RELATIVE"):
        value = pool_value(key)
        if value is None:
            continue
        if isinstance(value, str):
            with spiceypy.no_found_check():
                target = spiceypy.namfrm(value)
            if target == 0:
                raise KernelError(f"{key} = {value!r} names a frame no kernel defines")
            return int(target)
        return int(value)
    raise KernelError(f"TK frame {code} ({frame_name(code)}) has no TKFRAME_*_RELATIVE; the "
                      "frames kernel is incomplete")


def frame_chain(start: int) -> FrameChain:
    """Walk from frame ``start`` through TK frames to the first time-dependent one."""
    chain = [int(start)]
    code = int(start)
    for _ in range(_MAX_DEPTH):
        with spiceypy.no_found_check():
            _center, frame_class, _class_id, found = spiceypy.frinfo(code)
        if not found:
            raise KernelError(f"frame {code} is not defined by the furnished kernels; pass "
                              "the frames kernel (FK) or instrument kernel that defines it")
        if frame_class != _TK_CLASS:
            return FrameChain(tuple(chain), code)
        code = _relative(code)
        chain.append(code)
    raise KernelError(f"frame {start}: more than {_MAX_DEPTH} fixed offset frames in a row; "
                      "the frames kernel loops")
