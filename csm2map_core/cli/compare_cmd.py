"""``isistools csm2map-compare ISIS.cub CSM.tif``: where two map products agree."""

from __future__ import annotations

import argparse

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "csm2map-compare",
        help="compare an ISIS cam2map product with a csm2map product",
        description="Check that the two products share a grid (and say how they differ if "
        "not), count coverage (both valid, ISIS only, csm2map only), give DN-difference "
        "statistics and optionally write the 4-class disagreement mask.",
    )
    p.add_argument("isis", metavar="ISIS.cub", help="ISIS cam2map output cube")
    p.add_argument("csm", metavar="CSM.tif", help="csm2map output (GeoTIFF or ISIS cube)")
    p.add_argument("--json", action="store_true", help="print the statistics as JSON")
    p.add_argument("--mask-out", metavar="MASK.tif",
                   help="write the mask: 0 no data, 1 agree, 2 DN differs, 3 csm2map only, "
                   "4 ISIS only")
    p.add_argument("--tolerance", type=float, default=1.0, metavar="DN",
                   help="|difference| up to which two DNs agree (default 1)")
    p.add_argument("--quantize", action="store_true",
                   help="first store csm2map's float values as the ISIS cube's pixel type "
                   "(ISIS rounding and saturation), as cam2map's own output is stored")
    p.set_defaults(run=run, one_shot=True)


def run(args: argparse.Namespace) -> int:
    from ..compare.comparison import compare_products

    result = compare_products(args.isis, args.csm, tolerance=args.tolerance,
                              quantize=args.quantize)
    if args.mask_out:
        result.write_mask(args.mask_out)
    print(result.to_json() if args.json else result.summary())
    return 0
