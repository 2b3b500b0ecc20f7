"""Copy a run.h5 without its large per-sphere static arrays, to move results off a GPU machine.

    python benchmarks/slim_h5.py SRC DST [--max-mb 4] [--drop snapshots ...]

Every group, attribute and dataset is copied except datasets above --max-mb (uncompressed) outside
measure/, series/ and snapshots/, and every dataset under a --drop prefix (the final snapshot of a
full paper cell is ~50 MB); each skipped one is listed in the root attribute "skipped_datasets".
"""

import argparse

import h5py


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("src")
    ap.add_argument("dst")
    ap.add_argument("--max-mb", type=float, default=4.0)
    ap.add_argument("--drop", action="append", default=[], help="skip every dataset under this prefix (repeatable)")
    a = ap.parse_args()
    skipped = []
    with h5py.File(a.src, "r") as s, h5py.File(a.dst, "w") as d:
        d.attrs.update(s.attrs)

        def visit(name, obj):
            if isinstance(obj, h5py.Group):
                d.require_group(name).attrs.update(obj.attrs)
            elif any(name.startswith(p) for p in a.drop):
                skipped.append(name)
            elif obj.nbytes > a.max_mb * 2**20 and not name.startswith(("measure", "series", "snapshots")):
                skipped.append(name)
            else:
                s.copy(obj, d, name=name)

        s.visititems(visit)
        d.attrs["skipped_datasets"] = skipped
    print("skipped:", skipped)


if __name__ == "__main__":
    main()
