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
  differs, 3 csm2map only, 4 ISIS only.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass, field
from os import PathLike
from typing import Any

import numpy as np

from .errors import GridError
from .products import (
    Product,
    ProductGrid,
    load_product,
    match_grids,
    saturation_values,
    write_mask_geotiff,
)
from .special import HIS, HRS, LIS, LRS, NULL

__all__ = [
    "MASK_CLASSES",
    "SIGMA_WINDOW",
    "Comparison",
    "CompareResult",
    "compare_arrays",
    "compare_products",
    "load_product",
    "saturation_values",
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
DN_THRESHOLDS = (0.0, 0.5, 1.0, 5.0)
SIGMA_THRESHOLDS = (0.1, 0.5, 1.0)
SIGMA_WINDOW = 3
SIGMA_MIN_PIXELS = 5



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
    grid: ProductGrid | None = None
    sources: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> str:
        """The statistics, the grid report and the inputs as an indented JSON document."""
        doc = {"isis": self.sources.get("isis"), "csm2map": self.sources.get("csm2map"),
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
    in DN decides "agree" in the mask and one extra within-fraction.
    """
    isis_values = np.asarray(isis_values)
    csm_values = np.asarray(csm_values)
    if isis_values.ndim != 2 or isis_values.shape != csm_values.shape:
        raise GridError(f"array shapes differ: ISIS {isis_values.shape} vs csm2map "
                        f"{csm_values.shape}; compare rasters on the same grid")
    if not tolerance >= 0:
        raise ValueError(f"tolerance must be >= 0 DN, got {tolerance!r}")
    if csm_saturation is None:
        csm_saturation = saturation
    isis_valid, isis_dn, isis_sat = _data(isis_values, isis_special, saturation, "ISIS")
    csm_valid, csm_dn, csm_sat = _data(csm_values, csm_special, csm_saturation, "csm2map")

    both = isis_valid & csm_valid
    comparable = both & ~np.isnan(isis_dn) & ~np.isnan(csm_dn)
    diff = csm_dn[comparable] - isis_dn[comparable]
    adiff = np.abs(diff)

    mask = np.zeros(isis_values.shape, np.uint8)
    mask[both] = MASK_AGREE  # saturated pixels without a DN stay "agree"
    differs = np.zeros(isis_values.shape, bool)
    differs[comparable] = adiff > tolerance
    mask[differs] = MASK_DIFFERS
    mask[csm_valid & ~isis_valid] = MASK_CSM_ONLY
    mask[isis_valid & ~csm_valid] = MASK_ISIS_ONLY

    counts = np.bincount(mask.ravel(), minlength=5)
    n = int(diff.size)
    stats: dict[str, Any] = {
        "pixels": int(mask.size),
        "both_valid": int(both.sum()),
        "isis_only": int(counts[MASK_ISIS_ONLY]),
        "csm_only": int(counts[MASK_CSM_ONLY]),
        "neither": int(counts[MASK_NODATA]),
        "isis_valid": int(isis_valid.sum()),
        "csm_valid": int(csm_valid.sum()),
        "mask_differs": int(counts[MASK_ISIS_ONLY] + counts[MASK_CSM_ONLY]),
        "isis_saturated": int(isis_sat.sum()),
        "csm_saturated": int(csm_sat.sum()),
        "saturated_without_dn": int((both & ~comparable).sum()),
        "compared": n,
        "tolerance": float(tolerance),
        **_dn_stats(diff, adiff, tolerance),
        "local_sigma": _sigma_stats(isis_dn, isis_valid, comparable, adiff),
        "mask_counts": {MASK_CLASSES[k]: int(counts[k]) for k in MASK_CLASSES},
    }
    return Comparison(stats=stats, mask=mask)


def compare_products(
    isis_path: str | PathLike[str],
    csm_path: str | PathLike[str],
    *,
    tolerance: float = 1.0,
) -> Comparison:
    """Compare an ISIS cam2map cube with a csm2map product (GeoTIFF + PVL sidecar, or cube).

    The grids must agree, or differ only by whole-pixel offsets of the same resolution and
    projection (then the overlap is compared and ``grid_report`` says so); otherwise
    ``GridError`` says how they differ.
    """
    isis = load_product(isis_path)
    csm = load_product(csm_path)
    match = match_grids(isis.grid, csm.grid)
    result = compare_arrays(
        isis.values[match.isis_window], _window(isis.special, match.isis_window),
        csm.values[match.csm_window], csm_special=_window(csm.special, match.csm_window),
        tolerance=tolerance, saturation=isis.saturation, csm_saturation=csm.saturation,
    )
    result.grid_report = match.report
    result.grid = match.grid
    result.sources = {"isis": str(isis_path), "csm2map": str(csm_path)}
    result.stats["grid_identical"] = match.identical
    result.stats["isis_valid_outside_overlap"] = _valid_outside(isis, match.isis_window)
    result.stats["csm_valid_outside_overlap"] = _valid_outside(csm, match.csm_window)
    log.info("compared %s with %s: %s", isis_path, csm_path, match.report)
    return result


def _window(a: np.ndarray | None, win: tuple[slice, slice]) -> np.ndarray | None:
    return None if a is None else a[win]


def _valid_outside(p: Product, win: tuple[slice, slice]) -> int:
    valid = _valid(p.values, p.special)
    return int(valid.sum() - valid[win].sum())


def _valid(values: np.ndarray, special: np.ndarray | None) -> np.ndarray:
    return ~np.isnan(values) if special is None else special != NULL


def _data(values: np.ndarray, special: np.ndarray | None,
          saturation: tuple[float, float] | None, side: str
          ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(valid, DN as float64 with saturations filled in, saturated) of one side."""
    dn = values.astype(np.float64)
    if special is None:
        valid = ~np.isnan(dn)
        return valid, dn, np.zeros(dn.shape, bool)
    special = np.asarray(special)
    if special.shape != values.shape:
        raise GridError(f"{side} special-pixel classes have shape {special.shape}, values "
                        f"{values.shape}; pass the pair that open_cube().read() returned")
    low = (special == LRS) | (special == LIS)
    high = (special == HIS) | (special == HRS)
    if saturation is not None:
        dn[low], dn[high] = saturation
    return special != NULL, dn, low | high


def _fraction(hits: np.ndarray, n: int) -> float | None:
    return float(np.count_nonzero(hits)) / n if n else None


def _dn_stats(diff: np.ndarray, adiff: np.ndarray, tolerance: float) -> dict[str, Any]:
    n = diff.size
    if n == 0:
        none = dict.fromkeys(("mean", "std", "rms", "max_abs", "median_abs", "identical"))
        return {**none, "frac_within": {_key(t): None for t in DN_THRESHOLDS},
                "frac_within_tolerance": None}
    return {
        "mean": float(diff.mean()),
        "std": float(diff.std()),
        "rms": float(np.sqrt(np.mean(diff * diff))),
        "max_abs": float(adiff.max()),
        "median_abs": float(np.median(adiff)),
        "identical": _fraction(adiff == 0, n),
        "frac_within": {_key(t): _fraction(adiff <= t, n) for t in DN_THRESHOLDS},
        "frac_within_tolerance": _fraction(adiff <= tolerance, n),
    }


def _key(t: float) -> str:
    return f"{t:g}"


def _window_sum(a: np.ndarray, size: int) -> np.ndarray:
    """Sum of ``a`` over the size x size window centred on each pixel (zeros outside).

    Plain shifted additions: exact for integer DNs, unlike a running-mean filter.
    """
    h = size // 2
    p = np.pad(a, h)
    out = np.zeros(a.shape, np.float64)
    rows, cols = a.shape
    for dy in range(size):
        for dx in range(size):
            out += p[dy:dy + rows, dx:dx + cols]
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


def _sigma_stats(isis_dn: np.ndarray, isis_valid: np.ndarray, comparable: np.ndarray,
                 adiff: np.ndarray) -> dict[str, Any]:
    sigma, count = _local_sigma(isis_dn, isis_valid)
    enough = count[comparable] >= SIGMA_MIN_PIXELS
    s = sigma[comparable][enough]
    d = adiff[enough]
    n = int(s.size)
    return {
        "window": f"{SIGMA_WINDOW}x{SIGMA_WINDOW}",
        "min_valid_pixels": SIGMA_MIN_PIXELS,
        "pixels": n,
        "median_sigma": float(np.median(s)) if n else None,
        "frac_within": {_key(k): _fraction(d <= k * s, n) for k in SIGMA_THRESHOLDS},
    }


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
    lines.append(f"grid    : {c.grid_report}")
    lines.append(
        f"coverage: both valid {s['both_valid']:,} | ISIS only {s['isis_only']:,} | "
        f"csm2map only {s['csm_only']:,} | neither {s['neither']:,} "
        f"(of {s['pixels']:,} pixels)")
    for key in ("isis_valid_outside_overlap", "csm_valid_outside_overlap"):
        if s.get(key):
            lines.append(f"          {key.replace('_', ' ')}: {s[key]:,} (not compared)")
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
