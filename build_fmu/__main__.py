"""``python -m build_fmu [--out DIR] [NAME ...]``: build the three FMUs (default: build/fmus/) and,
when all three are built, the SSP file MaglevSystem.ssp and the container FMU MaglevClosedLoop.fmu
beside them (the semi-zero-power demo experiment's settings are their defaults), and the native C
FMUs (MaglevPlantC.fmu, MaglevControllerC.fmu, LinearMotorDisturbanceC.fmu and their FMI 3.0
versions *C3.fmu; see build_fmu.native) with the SSP file and the container FMU made from them
(MaglevSystemC.ssp, MaglevClosedLoopC.fmu)."""
import argparse
import sys

from build_fmu import DEFAULT_OUT, FMUS, build
from system.wiring import given_path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="python -m build_fmu", description=__doc__)
    ap.add_argument("--out", type=given_path, default=DEFAULT_OUT, help="folder for the FMUs")
    ap.add_argument("--no-system", action="store_true",
                    help="do not write MaglevSystem.ssp, MaglevClosedLoop.fmu (nor their native *C versions)")
    ap.add_argument("--no-native", action="store_true",
                    help="do not build the native C FMUs (MaglevPlantC.fmu, ..., FMI 2.0 and 3.0)")
    ap.add_argument("names", nargs="*", choices=[[], *FMUS], help="FMUs to build (default: all)")
    args = ap.parse_args(argv)
    for name, path in build(args.out, args.names or None, system=False if args.no_system else None,
                              native=False if args.no_native else None).items():
        print(f"built {name}: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
