"""Where a csm2map product agrees with the ISIS cam2map product of the same image.

``compare_products`` reads both files, checks that they share a map grid (and says
exactly how they differ when they do not), and hands the two rasters to
``compare_arrays``, which the viewer also calls per viewport.

Conventions
- Differences are csm2map minus ISIS, in DN (the cube's scaled values, Base + Multiplier *
  stored).
- Valid means "not Null". Saturated pixels are data on both sides: ISIS stores them as
  special values, a float32 GeoTIFF as numbers. An ISIS Hrs/His pixel counts as the pixel
  type's largest value (255 for UnsignedByte, 32767 SignedWord, 65535 UnsignedWord, after
  Base/Multiplier) and Lrs/Lis as its smallest (0, -32768, 0). A Real cube has no such
  value: its saturated pixels count as valid coverage but are left out of the DN
  statistics (``stats["saturated_without_dn"]`` says how many) and classed "agree".
- Local sigma: the population standard deviation of the ISIS DNs in the 3 x 3 window
  around each pixel, over the window's valid ISIS pixels; pixels whose window holds fewer
  than 5 of them are left out of the sigma-relative fractions.
- Mask classes (uint8): 0 no data on either side, 1 agree (|diff| <= tolerance), 2 DN
  differs, 3 csm2map only, 4 ISIS only. ``write_mask`` stores it as a GeoTIFF on the
  compared grid (nodata 0, a colour table, a ``.pvl`` sidecar with the Mapping group).
- Grids: see csm2map_core.compare.products.match_grids; products offset by whole pixels are
  compared on their overlap (the report and ``*_valid_outside_overlap`` say so).
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from os import PathLike
from typing import TYPE_CHECKING, Any

import numpy as np

from ..cube.special import HIS, HRS, LIS, LRS, NULL
from ..errors import GridError, OptionError
from .products import (
    Product,
    load_product,
    match_grids,
    read_provenance,
    write_mask_geotiff,
)

if TYPE_CHECKING:
    from ..grid.map_grid import MapGrid

__all__ = [
    "MASK_CLASSES",
    "FLAG_BOTH",
    "FLAG_CSM_ONLY",
    "FLAG_ISIS_ONLY",
    "FLAG_ISIS_SATURATED",
    "FLAG_CSM_SATURATED",
    "FLAG_NO_DN",
    "PixelClasses",
    "classify_pixels",
    "mask_classes",
    "SIGMA_WINDOW",
    "Comparison",
    "CompareResult",
    "compare_arrays",
    "compare_products",
    "load_isis_product",
]

log = logging.getLogger(__name__)

MASK_NODATA, MASK_AGREE, MASK_DIFFERS, MASK_CSM_ONLY, MASK_ISIS_ONLY = 0, 1, 2, 3, 4
MASK_CLASSES = {
    MASK_NODATA: "no data",
    MASK_AGREE: "agree",
    MASK_DIFFERS: "DN differs",
    MASK_CSM_ONLY: "csm2map only",
    MASK_ISIS_ONLY: "ISIS only",
}
#: Per-pixel flags of :func:`classify_pixels` (bits, so that the OR over a block of
#: pixels says which kinds it holds): both sides valid, one side only, saturated on a
#: side (counted as data), and both valid but without a DN to compare (Real cubes).
FLAG_BOTH, FLAG_CSM_ONLY, FLAG_ISIS_ONLY = 1, 2, 4
FLAG_ISIS_SATURATED, FLAG_CSM_SATURATED, FLAG_NO_DN = 8, 16, 32
DN_THRESHOLDS = (0.0, 0.5, 1.0, 5.0)
SIGMA_THRESHOLDS = (0.1, 0.5, 1.0)
SIGMA_WINDOW = 3
SIGMA_MIN_PIXELS = 5
_STRIP_PIXELS = 1 << 21  # pixels per strip: about 16 MB per float64 temporary


@dataclass
class Comparison:
    """The outcome of a comparison: statistics, the 4-class mask and the grid verdict.

    ``stats`` holds plain Python values only (JSON-serialisable, ``None`` where a number
    does not exist, e.g. the mean of no pixels). ``grid`` is the grid the mask lies on
    (``None`` when the caller gave bare arrays).
    """

    stats: dict[str, Any]
    mask: np.ndarray
    grid_report: str = "grids not checked (arrays given)"
    grid: MapGrid | None = None
    sources: dict[str, str] = field(default_factory=dict)
    #: how the csm2map product was made (its Csm2mapProvenance keys), when it says
    provenance: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> str:
        """The statistics, the grid report and the inputs as an indented JSON document."""
        doc = {"isis": self.sources.get("isis"), "csm2map": self.sources.get("csm2map"),
               "csm2map_provenance": self.provenance,
               "grid": self.grid_report, **self.stats}
        return json.dumps(doc, indent=2)

    def summary(self) -> str:
        """Human-readable lines for the command line."""
        return "\n".join(_summary_lines(self))

    def write_mask(self, path: str | PathLike[str]) -> None:
        """Write the mask as a uint8 GeoTIFF (nodata 0) on the compared grid.

        Raises ``GridError`` when the comparison was made on bare arrays (no grid).
        """
        if self.grid is None:
            raise GridError(f"{path}: cannot georeference the mask of an array comparison; "
                            "use compare_products, or write Comparison.mask yourself")
        write_mask_geotiff(path, self.mask, self.grid)


CompareResult = Comparison  # the name engine_api.md uses


def compare_arrays(
    isis_values: np.ndarray,
    isis_special: np.ndarray | None,
    csm_values: np.ndarray,
    *,
    tolerance: float = 1.0,
    saturation: tuple[float, float] | None = None,
    csm_special: np.ndarray | None = None,
    csm_saturation: tuple[float, float] | None = None,
) -> Comparison:
    """Compare two rasters on the same grid (lines x samples).

    ``isis_values`` float DNs, NaN at special pixels; ``isis_special`` the classes of
    csm2map_core.cube (0 valid, 1 Null, 2 Lrs, 3 Lis, 4 His, 5 Hrs) or ``None`` when NaN
    simply means "no data". ``csm_values`` float DNs, NaN where there is no data (a
    csm2map GeoTIFF); ``csm_special`` when it came from a cube. ``saturation`` is the
    (low, high) DN that Lrs/Lis and His/Hrs stand for (see ``saturation_values``;
    ``None``: no DN, e.g. a Real cube); ``csm_saturation`` defaults to it. ``tolerance``
    in DN decides "agree" in the mask and one extra within-fraction. Works in strips of
    lines: memory beyond the inputs is the uint8 mask plus two float32 per compared pixel
    (kept for the medians).
    """
    isis_values = np.asarray(isis_values)
    csm_values = np.asarray(csm_values)
    if isis_values.ndim != 2 or isis_values.shape != csm_values.shape:
        raise GridError(f"array shapes differ: ISIS {isis_values.shape} vs csm2map "
                        f"{csm_values.shape}; compare rasters on the same grid")
    _check_special(isis_special, isis_values.shape, "ISIS")
    _check_special(csm_special, csm_values.shape, "csm2map")
    if not tolerance >= 0:
        raise OptionError(f"tolerance = {tolerance!r}: must be a number of DN >= 0; "
                          "give --tolerance 1 for example")
    if csm_saturation is None:
        csm_saturation = saturation
    lines, samples = isis_values.shape
    step = max(1, _STRIP_PIXELS // max(samples, 1))
    halo = SIGMA_WINDOW // 2
    acc = _Accumulator(float(tolerance))
    mask = np.zeros(isis_values.shape, np.uint8)
    for r0 in range(0, lines, step):
        r1 = min(lines, r0 + step)
        e0, e1 = max(0, r0 - halo), min(lines, r1 + halo)  # rows the local sigma needs
        halo_isis = _data(isis_values[e0:e1], _rows(isis_special, e0, e1), saturation)
        sigma, count = _local_sigma(halo_isis[1], halo_isis[0])
        inner = slice(r0 - e0, r1 - e0)
        isis = (halo_isis[0][inner], halo_isis[1][inner], halo_isis[2][inner])
        csm = _data(csm_values[r0:r1], _rows(csm_special, r0, r1), csm_saturation)
        mask[r0:r1] = acc.add(_classify(isis, csm), sigma[inner], count[inner])
    return Comparison(stats=acc.stats(), mask=mask)


@dataclass(frozen=True)
class PixelClasses:
    """What :func:`classify_pixels` says about each pixel of two rasters on one grid.

    ``flags`` (uint8) holds the ``FLAG_*`` bits; ``difference`` is csm2map minus ISIS in
    DN (float64, saturated pixels at their saturation DN) where both sides have a DN,
    NaN elsewhere.
    """

    flags: np.ndarray
    difference: np.ndarray

    def mask(self, tolerance: float) -> np.ndarray:
        """The 4-class mask of ``compare_arrays`` at ``tolerance`` DN."""
        return mask_classes(self.flags, self.difference, tolerance)


def classify_pixels(
    isis_values: np.ndarray,
    isis_special: np.ndarray | None,
    csm_values: np.ndarray,
    *,
    saturation: tuple[float, float] | None = None,
    csm_special: np.ndarray | None = None,
    csm_saturation: tuple[float, float] | None = None,
) -> PixelClasses:
    """Per-pixel coverage, saturation and DN difference, as ``compare_arrays`` counts them.

    Arguments as for :func:`compare_arrays` (no tolerance: the flags and differences do
    not depend on it; :meth:`PixelClasses.mask` applies one). For callers that show the
    comparison pixel by pixel (the viewer), so that what they show is what
    ``csm2map-compare`` counts.
    """
    isis_values = np.asarray(isis_values)
    csm_values = np.asarray(csm_values)
    if isis_values.shape != csm_values.shape:
        raise GridError(f"array shapes differ: ISIS {isis_values.shape} vs csm2map "
                        f"{csm_values.shape}; compare rasters on the same grid")
    _check_special(isis_special, isis_values.shape, "ISIS")
    _check_special(csm_special, csm_values.shape, "csm2map")
    if csm_saturation is None:
        csm_saturation = saturation
    return _classify(_data(isis_values, isis_special, saturation),
                     _data(csm_values, csm_special, csm_saturation))


def mask_classes(flags: np.ndarray, difference: np.ndarray, tolerance: float) -> np.ndarray:
    """The mask class (uint8, ``MASK_CLASSES``) of ``flags`` and ``difference``.

    For one pixel this is ``compare_arrays``'s mask. For flags OR-ed over a block of
    pixels with the block's difference of largest magnitude it is the block's most
    severe class: ISIS only, then csm2map only, then DN differs, then agree.
    """
    both = (flags & FLAG_BOTH) != 0
    mask = np.where(both, np.uint8(MASK_AGREE), np.uint8(MASK_NODATA))
    with np.errstate(invalid="ignore"):
        mask[both & (np.abs(difference) > tolerance)] = MASK_DIFFERS
    mask[(flags & FLAG_CSM_ONLY) != 0] = MASK_CSM_ONLY
    mask[(flags & FLAG_ISIS_ONLY) != 0] = MASK_ISIS_ONLY
    return mask


def _classify(isis: tuple[np.ndarray, ...], csm: tuple[np.ndarray, ...]) -> PixelClasses:
    """Flags and difference from the ``_data`` tuples of both sides."""
    (iv, idn, isat), (cv, cdn, csat) = isis, csm
    both = iv & cv
    comparable = both & ~np.isnan(idn) & ~np.isnan(cdn)
    flags = both.astype(np.uint8)  # FLAG_BOTH
    flags[cv & ~iv] = FLAG_CSM_ONLY
    flags[iv & ~cv] = FLAG_ISIS_ONLY
    flags[isat] |= FLAG_ISIS_SATURATED
    flags[csat] |= FLAG_CSM_SATURATED
    flags[both & ~comparable] |= FLAG_NO_DN
    difference = np.full(iv.shape, np.nan)
    np.subtract(cdn, idn, out=difference, where=comparable)
    return PixelClasses(flags, difference)


def compare_products(
    isis_path: str | PathLike[str],
    csm_path: str | PathLike[str],
    *,
    tolerance: float = 1.0,
    quantize: bool = False,
) -> Comparison:
    """Compare an ISIS cam2map cube with a csm2map product (GeoTIFF + PVL sidecar, or cube).

    The grids must agree, or differ only by whole-pixel offsets of the same resolution and
    projection (then the overlap is compared and ``grid_report`` says so); otherwise
    ``GridError`` says how they differ. ``quantize`` first stores the csm2map DNs as the
    ISIS cube stores its own (pixel type, rounding, saturation: what ``--format isis``
    would have written), so that "identical" means bit-identical cube pixels.
    """
    isis = load_product(isis_path)
    csm = load_product(csm_path)
    if quantize:
        csm = csm.quantized_like(isis)
    match = match_grids(isis.grid, csm.grid)
    result = compare_arrays(
        isis.values[match.isis_window], _window(isis.special, match.isis_window),
        csm.values[match.csm_window], csm_special=_window(csm.special, match.csm_window),
        tolerance=tolerance, saturation=isis.saturation, csm_saturation=csm.saturation,
    )
    result.grid_report = match.report
    result.grid = match.grid
    result.sources = {"isis": str(isis_path), "csm2map": str(csm_path)}
    result.provenance = read_provenance(csm_path)
    result.stats["grid_identical"] = match.identical
    result.stats["quantized"] = f"as {isis.pixel_type}" if quantize else None
    result.stats["isis_valid_outside_overlap"] = _valid_outside(isis, match.isis_window)
    result.stats["csm_valid_outside_overlap"] = _valid_outside(csm, match.csm_window)
    log.info("compared %s with %s: %s", isis_path, csm_path, match.report)
    return result


def load_isis_product(path: str | PathLike[str]) -> Product:
    """An ISIS map cube whose grid csm2map can project into (its projection known).

    For the viewer, which asks the projector for the same pixels. ``GridError`` when
    the file is not a map cube, ``ProjectionError`` when csm2map cannot express its
    projection.
    """
    product = load_product(path)
    if product.kind != "cube":
        raise GridError(f"{path}: not an ISIS cube; give the ISIS cam2map product")
    product.grid.require_projection()
    return product


def _window(a: np.ndarray | None, win: tuple[slice, slice]) -> np.ndarray | None:
    return None if a is None else a[win]


def _valid_outside(p: Product, win: tuple[slice, slice]) -> int:
    valid = p.valid
    return int(valid.sum() - valid[win].sum())


def _check_special(special: np.ndarray | None, shape: tuple[int, ...], side: str) -> None:
    if special is not None and np.shape(special) != shape:
        raise GridError(f"{side} special-pixel classes have shape {np.shape(special)}, "
                        f"values {shape}; pass the pair that open_cube().read() returned")


def _rows(a: np.ndarray | None, r0: int, r1: int) -> np.ndarray | None:
    return None if a is None else np.asarray(a)[r0:r1]


def _data(values: np.ndarray, special: np.ndarray | None,
          saturation: tuple[float, float] | None
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(valid, DN as float64 with saturations filled in, saturated) of one side."""
    dn = values.astype(np.float64)
    if special is None:
        return ~np.isnan(dn), dn, np.zeros(dn.shape, bool)
    low = (special == LRS) | (special == LIS)
    high = (special == HIS) | (special == HRS)
    if saturation is not None:
        dn[low], dn[high] = saturation
    return special != NULL, dn, low | high


def _fraction(hits: int, n: int) -> float | None:
    return hits / n if n else None


class _Accumulator:
    """Coverage counts and difference moments, gathered strip by strip."""

    def __init__(self, tolerance: float) -> None:
        self.tolerance = tolerance
        self.classes = np.zeros(5, np.int64)
        self.counts = dict.fromkeys(("isis_valid", "csm_valid", "isis_saturated",
                                     "csm_saturated", "saturated_without_dn"), 0)
        self.n, self.mean, self.m2, self.sumsq, self.max_abs = 0, 0.0, 0.0, 0.0, 0.0
        self.identical = 0
        self.within = dict.fromkeys((*DN_THRESHOLDS, tolerance), 0)
        self.sigma_n = 0
        self.sigma_within = dict.fromkeys(SIGMA_THRESHOLDS, 0)
        self.adiff: list[np.ndarray] = []
        self.sigma: list[np.ndarray] = []

    def add(self, px: PixelClasses, sigma: np.ndarray, count: np.ndarray) -> np.ndarray:
        """Fold one strip in; return its mask."""
        flags, d = px.flags, px.difference
        comparable = ~np.isnan(d)
        diff = d[comparable]
        adiff = np.abs(diff)
        mask = mask_classes(flags, d, self.tolerance)  # saturated without a DN: "agree"
        self.classes += np.bincount(mask.ravel(), minlength=5)
        for key, bits in (("isis_valid", FLAG_BOTH | FLAG_ISIS_ONLY),
                          ("csm_valid", FLAG_BOTH | FLAG_CSM_ONLY),
                          ("isis_saturated", FLAG_ISIS_SATURATED),
                          ("csm_saturated", FLAG_CSM_SATURATED),
                          ("saturated_without_dn", FLAG_NO_DN)):
            self.counts[key] += int(np.count_nonzero(flags & bits))
        if diff.size:
            self._moments(diff, adiff)
            enough = count[comparable] >= SIGMA_MIN_PIXELS
            s, d = sigma[comparable][enough], adiff[enough]
            self.sigma_n += int(s.size)
            for k in SIGMA_THRESHOLDS:
                self.sigma_within[k] += int(np.count_nonzero(d <= k * s))
            self.sigma.append(s.astype(np.float32))
        return mask

    def _moments(self, diff: np.ndarray, adiff: np.ndarray) -> None:
        # Chan et al.'s pairwise update keeps the variance exact across strips.
        nb = int(diff.size)
        mb = float(diff.mean())
        m2b = float(np.sum((diff - mb) ** 2))
        n = self.n + nb
        delta = mb - self.mean
        self.mean += delta * nb / n
        self.m2 += m2b + delta * delta * self.n * nb / n
        self.n = n
        self.sumsq += float(np.dot(diff, diff))
        self.max_abs = max(self.max_abs, float(adiff.max()))
        self.identical += int(np.count_nonzero(adiff == 0))
        for t in self.within:
            self.within[t] += int(np.count_nonzero(adiff <= t))
        self.adiff.append(adiff.astype(np.float32))

    def stats(self) -> dict[str, Any]:
        n, c = self.n, self.classes
        has = n > 0
        sigma_all = np.concatenate(self.sigma) if self.sigma else np.zeros(0, np.float32)
        return {
            "pixels": int(c.sum()),
            "both_valid": int(c[MASK_AGREE] + c[MASK_DIFFERS]),
            "isis_only": int(c[MASK_ISIS_ONLY]),
            "csm_only": int(c[MASK_CSM_ONLY]),
            "neither": int(c[MASK_NODATA]),
            **{k: self.counts[k] for k in ("isis_valid", "csm_valid")},
            "mask_differs": int(c[MASK_ISIS_ONLY] + c[MASK_CSM_ONLY]),
            **{k: self.counts[k] for k in ("isis_saturated", "csm_saturated",
                                           "saturated_without_dn")},
            "compared": n,
            "tolerance": self.tolerance,
            "mean": self.mean if has else None,
            "std": float(np.sqrt(self.m2 / n)) if has else None,
            "rms": float(np.sqrt(self.sumsq / n)) if has else None,
            "max_abs": self.max_abs if has else None,
            "median_abs": float(np.median(np.concatenate(self.adiff))) if has else None,
            "identical": _fraction(self.identical, n),
            "frac_within": {_key(t): _fraction(self.within[t], n) for t in DN_THRESHOLDS},
            "frac_within_tolerance": _fraction(self.within[self.tolerance], n),
            "local_sigma": {
                "window": f"{SIGMA_WINDOW}x{SIGMA_WINDOW}",
                "min_valid_pixels": SIGMA_MIN_PIXELS,
                "pixels": self.sigma_n,
                "median_sigma": float(np.median(sigma_all)) if sigma_all.size else None,
                "frac_within": {_key(k): _fraction(self.sigma_within[k], self.sigma_n)
                                for k in SIGMA_THRESHOLDS},
            },
            "mask_counts": {MASK_CLASSES[k]: int(c[k]) for k in MASK_CLASSES},
        }


def _key(t: float) -> str:
    return f"{t:g}"


def _window_sum(a: np.ndarray, size: int) -> np.ndarray:
    """Sum of ``a`` over the size x size window centred on each pixel (zeros outside).

    Separable shifted additions: exact for integer DNs, unlike a running-mean filter.
    """
    h = size // 2
    rows, cols = a.shape
    p = np.pad(a.astype(np.float64, copy=False), ((0, 0), (h, h)))
    across = p[:, 0:cols].copy()
    for dx in range(1, size):
        across += p[:, dx:dx + cols]
    p = np.pad(across, ((h, h), (0, 0)))
    out = p[0:rows].copy()
    for dy in range(1, size):
        out += p[dy:dy + rows]
    return out


def _local_sigma(dn: np.ndarray, valid: np.ndarray, size: int = SIGMA_WINDOW
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(sigma, number of valid pixels) of the size x size window around each pixel."""
    ok = valid & ~np.isnan(dn)
    x = np.where(ok, dn, 0.0)
    n = _window_sum(ok.astype(np.float64), size)
    s1 = _window_sum(x, size)
    s2 = _window_sum(x * x, size)
    with np.errstate(invalid="ignore", divide="ignore"):
        var = (n * s2 - s1 * s1) / (n * n)
    return np.sqrt(np.clip(var, 0.0, None)), n


def _pct(x: float | None) -> str:
    return "n/a" if x is None else f"{100 * x:.3f} %"


def _num(x: float | None, fmt: str = ".4f") -> str:
    return "n/a" if x is None else format(x, fmt)


def _summary_lines(c: Comparison) -> list[str]:
    s = c.stats
    lines = []
    if c.sources:
        lines.append(f"ISIS    : {c.sources.get('isis')}")
        lines.append(f"csm2map : {c.sources.get('csm2map')}")
    for key in ("CAMERA_SOURCE", "CAMERA_MODEL_NAME", "CAMERA_FILE", "CAMERA_STATE_SHA256",
                "CAMERA_ADJUSTED_PARAMETERS", "SHAPE_MODEL", "DEM_FILE", "CSM2MAP_VERSION"):
        if key in c.provenance:
            lines.append(f"          {key} = {c.provenance[key]}")
    lines.append(f"grid    : {c.grid_report}")
    if s.get("quantized"):
        lines.append(f"csm2map DNs stored {s['quantized']} before comparing (ISIS rounding)")
    lines.append(
        f"coverage: both valid {s['both_valid']:,} | ISIS only {s['isis_only']:,} | "
        f"csm2map only {s['csm_only']:,} | neither {s['neither']:,} "
        f"(of {s['pixels']:,} pixels)")
    for key, side in (("isis_valid_outside_overlap", "ISIS"),
                      ("csm_valid_outside_overlap", "csm2map")):
        if s.get(key):
            lines.append(f"          {side} valid pixels outside the overlap: {s[key]:,} "
                         "(not compared)")
    if s["isis_saturated"] or s["csm_saturated"]:
        lines.append(f"saturated (counted as data): ISIS {s['isis_saturated']:,}, csm2map "
                     f"{s['csm_saturated']:,}; without a DN: {s['saturated_without_dn']:,}")
    lines.append(f"DN difference csm2map - ISIS on {s['compared']:,} pixels: "
                 f"mean {_num(s['mean'], '+.4f')}  std {_num(s['std'])}  rms {_num(s['rms'])}"
                 f"  max |d| {_num(s['max_abs'])}  median |d| {_num(s['median_abs'])}")
    within = "  ".join(f"<= {k} DN {_pct(v)}" for k, v in s["frac_within"].items())
    lines.append(f"within  : {within}  <= tolerance {s['tolerance']:g} DN "
                 f"{_pct(s['frac_within_tolerance'])}")
    ls = s["local_sigma"]
    rel = "  ".join(f"<= {k} sigma {_pct(v)}" for k, v in ls["frac_within"].items())
    lines.append(f"relative: {rel}  (ISIS local sigma, {ls['window']} window, "
                 f"median {_num(ls['median_sigma'], '.3f')} DN, {ls['pixels']:,} pixels)")
    mc = s["mask_counts"]
    lines.append("mask    : " + " | ".join(
        f"{k} {MASK_CLASSES[k]} {mc[MASK_CLASSES[k]]:,}" for k in MASK_CLASSES))
    return lines
