"""Ephemerides from furnished NAIF kernels (the kernel route's EphemerisSource).

What is computed, at the times the builder asks for (see ``isd.ephemeris``):

- instrument position: the spacecraft relative to the target, J2000, km and km/s, with
  the light-time correction the instrument kernel asks for (``INS<ik>_LIGHTTIME_CORRECTION``,
  default ``LT+S``; a driver may impose one). ``INS<ik>_SWAP_OBSERVER_TARGET = TRUE``
  computes the target seen from the spacecraft and negates it;
  ``INS<ik>_LT_SURFACE_CORRECT = TRUE`` (with ``LT+S``) takes the light time to the
  surface: observer(t) and target(t - lt + (a + c) / 2 / c), both from the solar
  system barycentre without correction (ale's ``NaifSpice.sensor_position``);
  ``INS<ik>_SPK_TIME_BIAS`` shifts the evaluation time (ISIS ``Spice::init``).
- instrument pointing: J2000 -> the first time-dependent frame of the sensor's chain,
  at ``t + INS<ik>_CK_TIME_BIAS`` (MGS MOC: -1.15 s), plus the constant rotation;
- body rotation: J2000 -> the target's body-fixed frame (``cidfrm``) the same way;
- sun: the Sun relative to the target, J2000, ``LT+S`` (as ale).

Ids: the instrument code from the label; spacecraft (SPK and SCLK) code ``ik / 1000``
truncated, as ISIS (``Spice::init``), unless a driver names another; the target from
``bodn2c(TargetName)``. The source is only valid inside the ``furnished`` block that
loaded its kernels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import spiceypy
from spiceypy.utils.exceptions import SpiceyError

from ...errors import KernelError
from ..quaternions import matrix_to_quaternion
from ..spice_tables import PositionStates, RotationStates
from .frame_chain import frame_chain
from .furnish import spice_call
from .live_pool import LivePool

__all__ = ["NaifSource", "NaifIds", "naif_ids", "spacecraft_code"]

J2000 = 1


def spacecraft_code(ikid: int) -> int:
    """ISIS's spacecraft code of an instrument code: ``ik / 1000`` truncated (C division)."""
    return int(ikid / 1000)


def _truthy(value: object) -> bool:
    return str(value).strip().upper() in ("TRUE", "T", "YES", "1", "1.0")


@dataclass(frozen=True)
class NaifIds:
    """NAIF codes of one observation."""

    ikid: int
    spacecraft: int
    target: int
    target_name: str
    target_frame: int


def naif_ids(ikid: int, target_name: str, fallback_target: Callable[[], int],
             source: str = "") -> NaifIds:
    """Ids from the furnished kernels (target by name, else ``fallback_target()``)."""
    name = " ".join(str(target_name or "").split())
    with spiceypy.no_found_check():
        code, found = spiceypy.bodn2c(name)
    target = int(code) if found else int(fallback_target())
    with spiceypy.no_found_check():
        frame, _frame_name, found = spiceypy.cidfrm(target)
    if not found:
        raise KernelError(f"{source}: no body-fixed frame for target {name!r} ({target}); "
                          "pass the PCK or frames kernel that defines it with --kernel FILE")
    return NaifIds(int(ikid), spacecraft_code(ikid), target, name or str(target), int(frame))


def _rotations(frame: str, times: np.ndarray, what: str
               ) -> tuple[np.ndarray, np.ndarray | None]:
    """J2000 -> ``frame`` matrices (n, 3, 3) and angular velocities (n, 3) rad/s at
    ``times`` (``sxform`` + ``xf2rav``: the frame's rate relative to J2000, in J2000), or
    no rates when the kernels have none (a CK without angular velocity)."""
    try:
        states = [spiceypy.sxform("J2000", frame, e) for e in times]
    except SpiceyError:
        matrices = [spice_call(f"{what} at ET {e:.6f}", spiceypy.pxform, "J2000", frame, e)
                    for e in times]
        return np.array(matrices), None
    pairs = [spiceypy.xf2rav(state) for state in states]
    return np.array([p[0] for p in pairs]), np.array([p[1] for p in pairs])


class NaifSource:
    """The :class:`~csm2map_core.isd.ephemeris.EphemerisSource` of furnished kernels."""

    route = "kernels"

    def __init__(self, ids: NaifIds, pool: LivePool, source: str = "") -> None:
        self.ids = ids
        self.pool = pool
        self.source = source

    # -- times ---------------------------------------------------------------------

    def clock_to_et(self, count: str, sclk: int | None = None) -> float:
        """Ephemeris time of a spacecraft clock string (``scs2e``)."""
        code = self.ids.spacecraft if sclk is None else int(sclk)
        return float(spice_call(f"{self.source}: clock count {count!r} of {code}",
                                spiceypy.scs2e, code, str(count).strip().strip('"')))

    def ticks_to_et(self, ticks: float, sclk: int | None = None) -> float:
        """Ephemeris time of a clock count given as a number of ticks (``sct2e``)."""
        code = self.ids.spacecraft if sclk is None else int(sclk)
        return float(spice_call(f"{self.source}: clock ticks {ticks!r} of {code}",
                                spiceypy.sct2e, code, float(ticks)))

    def utc_to_et(self, text: str) -> float:
        """Ephemeris time of a UTC string (``str2et``; ISIS's ``YYYY-DDDThh:mm:ss`` too)."""
        return float(spice_call(f"{self.source}: time {text!r}", spiceypy.str2et,
                                str(text).strip()))

    def exposure_time(self, recipe: Callable[[], float]) -> float:
        """The driver's exposure time: its recipe from the label and the kernels."""
        return float(recipe())

    # -- states ----------------------------------------------------------------------

    def _float(self, key: str, default: float = 0.0) -> float:
        value = self.pool.get(key)
        if value is None:
            return default
        return float(value[0] if isinstance(value, list) else value)

    def _text(self, key: str, default: str) -> str:
        value = self.pool.get(key)
        if value is None:
            return default
        return str(value[0] if isinstance(value, list) else value).strip()

    def instrument_position(self, times: np.ndarray, *, abcorr: str | None = None,
                            spacecraft: int | None = None) -> PositionStates:
        """Spacecraft position and velocity relative to the target (module docstring)."""
        ik = self.ids.ikid
        correction = abcorr or self._text(f"INS{ik}_LIGHTTIME_CORRECTION", "LT+S")
        swap = _truthy(self._text(f"INS{ik}_SWAP_OBSERVER_TARGET", "FALSE"))
        surface = _truthy(self._text(f"INS{ik}_LT_SURFACE_CORRECT", "FALSE"))
        et = np.asarray(times, dtype=float) + self._float(f"INS{ik}_SPK_TIME_BIAS")
        sc = str(self.ids.spacecraft if spacecraft is None else spacecraft)
        body = str(self.ids.target)
        target, observer = (body, sc) if swap else (sc, body)
        what = f"{self.source}: position of {sc} relative to {body}"
        if surface and correction.upper().replace(" ", "") == "LT+S":
            _, lt = spice_call(what, spiceypy.spkezr, target, et, "J2000", correction, observer)
            radii = self.radii()
            radius_lt = (radii[0] + radii[2]) / 2.0 / spiceypy.clight()
            observer_ssb, _ = spice_call(what, spiceypy.spkezr, observer, et, "J2000", "NONE",
                                         "SSB")
            target_ssb, _ = spice_call(what, spiceypy.spkezr, target,
                                       et - np.asarray(lt) + radius_lt, "J2000", "NONE", "SSB")
            states = np.asarray(target_ssb) - np.asarray(observer_ssb)
        else:
            states, _ = spice_call(what, spiceypy.spkezr, target, et, "J2000", correction,
                                   observer)
            states = np.asarray(states)
        states = states.reshape(-1, 6) * (-1.0 if swap else 1.0)
        return PositionStates(np.asarray(times, dtype=float).copy(), states[:, :3].copy(),
                              states[:, 3:].copy())

    def sun_position(self, times: np.ndarray) -> PositionStates:
        """The Sun relative to the target, J2000, LT+S (km, km/s)."""
        states, _ = spice_call(f"{self.source}: position of the Sun", spiceypy.spkezr, "SUN",
                               np.asarray(times, dtype=float), "J2000", "LT+S",
                               str(self.ids.target))
        states = np.asarray(states).reshape(-1, 6)
        return PositionStates(np.asarray(times, dtype=float).copy(), states[:, :3].copy(),
                              states[:, 3:].copy())

    def _rotation(self, start: int, times: np.ndarray, bias: float, what: str
                  ) -> RotationStates:
        chain = frame_chain(start)
        name = spiceypy.frmnam(chain.moving)
        t = np.asarray(times, dtype=float) + bias
        matrices, rates = _rotations(name, t, f"{self.source}: {what}")
        fixed = len(chain.constant_frames) > 1  # as the tables: no constant part, no keys
        return RotationStates(np.asarray(times, dtype=float).copy(),
                              matrix_to_quaternion(matrices), rates, [chain.moving, J2000],
                              list(chain.constant_frames) if fixed else None,
                              chain.constant_rotation(float(t[0])) if fixed else None)

    def instrument_pointing(self, times: np.ndarray, *, sensor_frame: int | None = None
                            ) -> RotationStates:
        """J2000 -> sensor frame rotations at ``times`` (CK time bias applied)."""
        frame = self.ids.ikid if sensor_frame is None else int(sensor_frame)
        bias = self._float(f"INS{self.ids.ikid}_CK_TIME_BIAS")
        return self._rotation(frame, times, bias, f"pointing of frame {frame}")

    def body_rotation(self, times: np.ndarray) -> RotationStates:
        """J2000 -> the target's body-fixed frame at ``times``."""
        return self._rotation(self.ids.target_frame, times, 0.0,
                              f"rotation of {self.ids.target_name}")

    def radii(self) -> list[float]:
        """``BODY<target>_RADII`` (km)."""
        return self.pool.require_list(f"BODY{self.ids.target}_RADII", 3)
