"""The SensorModel interface and the pieces both native models share.

Conventions (all models, all methods):

- Image coordinates are CSM (line, sample): (0, 0) is the outer corner of the first
  pixel, its centre is (0.5, 0.5); ISIS line/sample = CSM + 0.5.
- Ground coordinates are body-fixed Cartesian metres; heights are metres above the ISD's
  biaxial ellipsoid (semi-major ``radii[0]``, semi-minor ``radii[1]``) or, with
  ``ellipsoid="triaxial"``, radii + height of the triaxial body.
- Times are TDB ephemeris seconds (absolute, as in the ISD).

Models are immutable: every array is read-only and attributes cannot be re-bound after
construction, so one model can serve many threads at once.
"""

from __future__ import annotations

import abc
import logging
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import SensorModelError
from ..jit import ngjit
from .distortion import Distortion, distortion_from_isd, kernel_tag
from .ellipsoid import intersect_biaxial, intersect_triaxial
from .isd_access import IsdReader, unit_to_metres

__all__ = ["SensorModel", "NativeSensorModel", "FocalPlane", "focal_plane_from_isd",
           "triaxial_radii_from_isd", "frozen_array", "pixel_to_focal", "focal_to_pixel"]

log = logging.getLogger(__name__)

_RADII_KEY = re.compile(r"^BODY(-?\d+)_RADII$")


def frozen_array(a: Any, dtype: Any = np.float64) -> np.ndarray:
    """A C-contiguous read-only copy of ``a``."""
    out = np.array(a, dtype=dtype, copy=True, order="C")
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class FocalPlane:
    """Detector geometry shared by the line-scan and frame models (usgscsm's state).

    ``itrans_s``/``itrans_l`` map focal-plane mm (x, y) to detector sample/line
    (``s = S0 + S1 x + S2 y``); ``center_*`` is ISD ``detector_center``; ``starting_*``
    the first detector sample/line read out; ``summing`` factors per axis.
    """

    focal_length: float
    itrans_s: np.ndarray
    itrans_l: np.ndarray
    center_sample: float
    center_line: float
    starting_sample: float
    starting_line: float
    sample_summing: float
    line_summing: float
    distortion: Distortion

    @property
    def pixel_pitch(self) -> tuple[float, float]:
        """Detector (line, sample) pixel pitch in mm along the focal-plane image axes."""
        det = self.itrans_l[1] * self.itrans_s[2] - self.itrans_l[2] * self.itrans_s[1]
        # The columns of the inverse map are the focal-plane steps of one line / sample.
        line_step = np.hypot(self.itrans_s[2], self.itrans_s[1]) / abs(det)
        sample_step = np.hypot(self.itrans_l[2], self.itrans_l[1]) / abs(det)
        return float(line_step), float(sample_step)

    def packed(self) -> np.ndarray:
        """Parameters as one float vector for the numba kernels (see ``P_*`` indices)."""
        return frozen_array([
            self.focal_length, *self.itrans_s, *self.itrans_l, self.center_sample,
            self.center_line, self.sample_summing, self.line_summing, self.starting_sample,
            self.starting_line,
        ])


# indices into FocalPlane.packed()
P_F, P_S0, P_S1, P_S2, P_L0, P_L1, P_L2 = 0, 1, 2, 3, 4, 5, 6
P_SO, P_LO, P_SS, P_LS, P_STS, P_STL = 7, 8, 9, 10, 11, 12


@ngjit
def pixel_to_focal(line, sample, P):
    """CSM (line, sample) -> distorted focal-plane (x, y) mm (usgscsm's
    computeDistortedFocalPlaneCoordinates: summing, starting pixel, centre, inverse iTrans).
    The line scanner passes line 0: its detector is one line."""
    det_l = line * P[P_LS] + P[P_STL]
    det_s = sample * P[P_SS] + P[P_STS]
    t1 = det_l - P[P_LO] - P[P_L0]
    t2 = det_s - P[P_SO] - P[P_S0]
    det = P[P_L1] * P[P_S2] - P[P_L2] * P[P_S1]
    return (P[P_S2] * t1 - P[P_L2] * t2) / det, (-P[P_S1] * t1 + P[P_L1] * t2) / det


@ngjit
def focal_to_pixel(x, y, P):
    """Distorted focal-plane (x, y) mm -> CSM (line, sample) (usgscsm's computePixel)."""
    det_l = P[P_L0] + P[P_L1] * x + P[P_L2] * y + P[P_LO]
    det_s = P[P_S0] + P[P_S1] * x + P[P_S2] * y + P[P_SO]
    return (det_l - P[P_STL]) / P[P_LS], (det_s - P[P_STS]) / P[P_SS]


def focal_plane_from_isd(r: IsdReader) -> FocalPlane:
    """Read the focal-plane keys of an ISD, checking that they make an invertible map."""
    f = r.float("focal_length_model.focal_length")
    if f == 0.0:
        raise r.error("focal_length_model.focal_length", "is 0", "give the focal length in mm")
    its = r.array("focal2pixel_samples", (3,))
    itl = r.array("focal2pixel_lines", (3,))
    det = itl[1] * its[2] - itl[2] * its[1]
    if det == 0.0:
        raise r.error("focal2pixel_lines", "and 'focal2pixel_samples' are singular",
                      "check the iTrans coefficients of the instrument kernel")
    ss = r.float("detector_sample_summing", 1.0)
    ls = r.float("detector_line_summing", 1.0)
    for key, v in (("detector_sample_summing", ss), ("detector_line_summing", ls)):
        if v <= 0:
            raise r.error(key, f"is {v}, must be positive")
    return FocalPlane(
        focal_length=f,
        itrans_s=frozen_array(its),
        itrans_l=frozen_array(itl),
        center_sample=r.float("detector_center.sample"),
        center_line=r.float("detector_center.line"),
        starting_sample=r.float("starting_detector_sample", 0.0),
        starting_line=r.float("starting_detector_line", 0.0),
        sample_summing=ss,
        line_summing=ls,
        distortion=distortion_from_isd(r),
    )


def biaxial_radii_from_isd(r: IsdReader) -> tuple[float, float]:
    """(semi-major, semi-minor) in metres from ``radii``."""
    scale = unit_to_metres(r.get("radii.unit", "km"))
    a = r.float("radii.semimajor") * scale
    b = r.float("radii.semiminor", a / scale) * scale
    if a <= 0 or b <= 0:
        raise r.error("radii", f"holds non-positive radii ({a}, {b} m)")
    return a, b


def triaxial_radii_from_isd(r: IsdReader, biaxial: tuple[float, float]
                            ) -> tuple[float, float, float]:
    """(a, b, c) metres from ``naif_keywords`` BODY<code>_RADII (km), else biaxial.

    With several BODY*_RADII keys, the one closest to the ISD's semi-major axis is used.
    """
    naif = r.get("naif_keywords", {})
    best: tuple[float, float, float] | None = None
    if isinstance(naif, Mapping):
        for key, value in naif.items():
            if not _RADII_KEY.match(str(key)):
                continue
            arr = np.asarray(value, dtype=np.float64).ravel() * 1000.0
            if arr.size != 3 or not np.all(arr > 0):
                raise r.error(f"naif_keywords.{key}", "must hold three positive radii (km)")
            cand = (float(arr[0]), float(arr[1]), float(arr[2]))
            if best is None or abs(cand[0] - biaxial[0]) < abs(best[0] - biaxial[0]):
                best = cand
    if best is None:
        return (biaxial[0], biaxial[0], biaxial[1])
    return best


class SensorModel(abc.ABC):
    """A CSM-style sensor model over one image (see the module docstring for units)."""

    kind: str = ""
    # Set once in __init__ (the model is immutable afterwards):
    name: str
    #: (lines, samples)
    image_size: tuple[int, int]
    #: (semi-major, semi-minor) metres, the ISD's ellipsoid
    radii: tuple[float, float]
    #: (a, b, c) metres, the body's three radii where the ISD's NAIF keywords hold them
    triaxial_radii: tuple[float, float, float]
    focal: FocalPlane
    #: (min, max) metres above the ellipsoid
    reference_height: tuple[float, float]
    #: center_ephemeris_time (s past J2000, TDB)
    center_time: float

    def __init__(self, reader: IsdReader, focal: FocalPlane | None = None) -> None:
        if focal is None:
            focal = focal_plane_from_isd(reader)
        lines = int(reader.float("image_lines"))
        samples = int(reader.float("image_samples"))
        if lines <= 0 or samples <= 0:
            raise reader.error("image_lines", f"gives an empty image {lines}x{samples}")
        radii = biaxial_radii_from_isd(reader)
        self._init_common(reader.name, (lines, samples), radii,
                          triaxial_radii_from_isd(reader, radii), focal,
                          (reader.float("reference_height.minheight", -1000.0),
                           reader.float("reference_height.maxheight", 1000.0)),
                          reader.float("center_ephemeris_time"))

    def _init_common(self, name: str, image_size: tuple[int, int], radii: tuple[float, float],
                     triaxial: tuple[float, float, float], focal: FocalPlane,
                     reference_height: tuple[float, float], center_time: float) -> None:
        """What every model holds, whatever it was built from (an ISD or a state)."""
        self._set("name", name)
        self._set("image_size", image_size)
        self._set("radii", radii)
        self._set("triaxial_radii", triaxial)
        self._set("focal", focal)
        self._set("reference_height", reference_height)
        self._set("center_time", center_time)

    # -- immutability -----------------------------------------------------------------
    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable (tried to set {name!r})")

    def __delattr__(self, name: str) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable (tried to delete {name!r})")

    def __repr__(self) -> str:
        lines, samples = self.image_size
        return f"<{type(self).__name__} {self.name} {lines}x{samples} ({self.kind})>"

    # -- to be provided by the models -------------------------------------------------
    @abc.abstractmethod
    def _rays(self, line: np.ndarray, sample: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sensor positions (N, 3) m and (not necessarily unit) look vectors (N, 3)."""

    @abc.abstractmethod
    def ground_to_image(self, xyz: Any, tolerance: float = 1e-6) -> np.ndarray:
        """Body-fixed xyz (N, 3) m -> (N, 2) CSM [line, sample]; NaN rows: no solution."""

    @abc.abstractmethod
    def line_time(self, line: Any) -> np.ndarray:
        """Ephemeris time (s) at which CSM image ``line`` was exposed (its middle)."""

    _root = "smaller"

    def _look_sign(self) -> float:
        """+1 or -1: the camera-axis sign that makes look vectors point at the body.

        usgscsm's line scanner builds rays (-x, -y, -f) while NAIF camera frames look
        along +z; its intersection takes the root of smaller magnitude, so the sign never
        mattered there. We fix it once, from a 3x3 grid of rays, so that look vectors
        point down and points behind the camera can be rejected.
        """
        lines, samples = self.image_size
        ll, ss = np.meshgrid([0.0, lines / 2, lines], [0.0, samples / 2, samples])
        pos, look = self._rays(ll.ravel(), ss.ravel())
        toward = -np.sum(pos * look, axis=1)
        return 1.0 if np.nansum(toward) >= 0 else -1.0

    # -- shared API ---------------------------------------------------------------------
    @staticmethod
    def _pixels(line: Any, sample: Any, *more: Any) -> tuple[tuple[int, ...], list[np.ndarray]]:
        arrs = np.broadcast_arrays(
            *(np.asarray(v, dtype=np.float64) for v in (line, sample, *more)))
        shape = arrs[0].shape
        return shape, [np.ascontiguousarray(a).reshape(-1) for a in arrs]

    def image_to_ground(self, line: Any, sample: Any, height: Any = 0.0,
                        ellipsoid: str = "biaxial", miss: str = "nan") -> np.ndarray:
        """CSM (line, sample) at ``height`` m -> body-fixed xyz (N, 3) metres.

        Arguments broadcast together; the result has their broadcast shape + (3,) (a
        scalar call gives (1, 3)). ``ellipsoid="biaxial"`` (usgscsm's, radii + h) or
        ``"triaxial"`` (naif BODY<code>_RADII + h, as ISIS). Rays that miss give NaN;
        ``miss="closest"`` returns usgscsm's point of closest approach instead (biaxial).
        """
        if miss not in ("nan", "closest"):
            raise SensorModelError(f"miss={miss!r} is unknown; use 'nan' or 'closest'")
        shape, (ln, sm, h) = self._pixels(line, sample, height)
        pos, look = self._rays(ln, sm)
        if ellipsoid == "biaxial":
            out = intersect_biaxial(pos, look, self.radii[0], self.radii[1], h, self._root,
                                    closest=miss == "closest")
        elif ellipsoid == "triaxial":
            out = intersect_triaxial(pos, look, self.triaxial_radii, h)
        else:
            raise SensorModelError(f"ellipsoid={ellipsoid!r} is unknown; use 'biaxial' or "
                                   "'triaxial'")
        return out.reshape((*shape, 3)) if shape else out.reshape(1, 3)

    def rays(self, line: Any, sample: Any) -> tuple[np.ndarray, np.ndarray]:
        """(sensor positions (N, 3) m, unit look vectors (N, 3)), body-fixed, in one pass."""
        shape, (ln, sm) = self._pixels(line, sample)
        pos, look = self._rays(ln, sm)
        look = look / np.linalg.norm(look, axis=-1, keepdims=True)
        out = (*shape, 3) if shape else (1, 3)
        return pos.reshape(out), look.reshape(out)

    def look_vector(self, line: Any, sample: Any) -> np.ndarray:
        """Unit look vectors (N, 3), body-fixed, for CSM (line, sample)."""
        shape, (ln, sm) = self._pixels(line, sample)
        _, look = self._rays(ln, sm)
        look = look / np.linalg.norm(look, axis=-1, keepdims=True)
        return look.reshape((*shape, 3)) if shape else look.reshape(1, 3)

    def sensor_position(self, line: Any, sample: Any) -> np.ndarray:
        """Body-fixed sensor position (N, 3) metres when CSM (line, sample) was exposed."""
        shape, (ln, sm) = self._pixels(line, sample)
        pos = self._positions(ln, sm)
        return pos.reshape((*shape, 3)) if shape else pos.reshape(1, 3)

    def _positions(self, line: np.ndarray, sample: np.ndarray) -> np.ndarray:
        """Sensor positions (N, 3) m, as :meth:`_rays` gives them (a model may skip the
        look vectors)."""
        return self._rays(line, sample)[0]

    def ground_resolution(self, line: Any, sample: Any, height: Any = 0.0,
                          ellipsoid: str = "biaxial") -> tuple[np.ndarray, np.ndarray]:
        """(line_res, sample_res) in metres per pixel at CSM (line, sample), as ISIS.

        ISIS Camera::LineResolution / SampleResolution: slant distance sensor -> ground
        point divided by (focal length / pixel pitch), times the line / sample summing.
        No obliquity correction (that is ISIS's ObliqueDetectorResolution). NaN off-body.
        """
        shape, (ln, sm, h) = self._pixels(line, sample, height)
        ground = self.image_to_ground(ln, sm, h, ellipsoid).reshape(-1, 3)
        pos, _ = self._rays(ln, sm)
        dist = np.linalg.norm(ground - pos, axis=-1)
        pitch_line, pitch_sample = self.focal.pixel_pitch
        f = abs(self.focal.focal_length)
        line_res = dist * pitch_line / f * self.focal.line_summing
        sample_res = dist * pitch_sample / f * self.focal.sample_summing
        if not shape:
            return line_res.reshape(1), sample_res.reshape(1)
        return line_res.reshape(shape), sample_res.reshape(shape)

    @staticmethod
    def _ground(xyz: Any) -> np.ndarray:
        g = np.ascontiguousarray(np.asarray(xyz, dtype=np.float64))
        if g.ndim == 1:
            g = g.reshape(1, -1)
        if g.shape[-1] != 3:
            raise SensorModelError(f"ground points have shape {g.shape}; pass (N, 3) metres")
        return np.ascontiguousarray(g.reshape(-1, 3))

    @staticmethod
    def _check_tolerance(tolerance: float) -> float:
        tol = float(tolerance)
        if not tol > 0:
            raise SensorModelError(f"tolerance={tolerance!r}: must be a positive number of "
                                   "pixels")
        return tol


class NativeSensorModel(SensorModel):
    """Our own numba models (line scanner, frame, push frame): the focal-plane state
    their kernels share, set once by :meth:`_set_optics`."""

    #: packed focal plane (iTrans, centre, summing, focal length; FocalPlane.packed)
    _P: np.ndarray
    #: lens distortion: kernel tag (distortion.kernel_tag: the kernels compile for one
    #: model), coefficients, ISIS model tuple ((model,) or ())
    _dkind: tuple[int, ...]
    _dcoef: np.ndarray
    _disis: tuple[Any, ...]
    #: sun positions for sun_position (None without a sun_position block)
    _sun: Any
    #: +1 or -1: the camera-axis sign that makes look vectors point at the body
    _zsign: float

    def _set_optics(self, sun: Any) -> None:
        """The focal plane's and distortion's kernel state and the sun table, then the
        look sign, which needs the rays: call it once the model's own state is set."""
        focal = self.focal
        self._set("_P", focal.packed())
        self._set("_dkind", kernel_tag(focal.distortion.kind))
        self._set("_dcoef", focal.distortion.coeffs)
        self._set("_disis", focal.distortion.isis)
        self._set("_sun", sun)
        self._set("_zsign", 1.0)
        self._set("_zsign", self._look_sign())
