"""Positions of a TUM trajectory file (`timestamp tx ty tz qx qy qz qw`), shared by the scripts."""


def positions(path, decimals):
    """{timestamp rounded to `decimals`: (tx, ty, tz)} of the TUM file at `path`; a line that is
    not 8 fields is an error naming it."""
    out = {}
    with open(path) as f:
        for number, line in enumerate(f, 1):
            fields = line.split()
            if not fields or fields[0].startswith("#"):
                continue
            if len(fields) != 8:
                raise SystemExit(f"{path}:{number}: expected 8 fields, got {len(fields)}")
            out[round(float(fields[0]), decimals)] = tuple(map(float, fields[1:4]))
    return out
