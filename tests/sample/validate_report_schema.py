#!/usr/bin/env python3
"""Validates report.json files against docs/report.schema.json (JSON Schema draft 2020-12).

Usage: validate_report_schema.py SCHEMA REPORT.json...
Uses the Debian package python3-jsonschema; exits 77 (ctest SKIP_RETURN_CODE) when it is not
installed, 1 naming every violation (file, JSON pointer, problem), 0 when all files are valid.
"""
import json
import sys

try:
    import jsonschema
except ImportError:
    print("python3-jsonschema is not installed: schema validation skipped")
    sys.exit(77)


def main(argv):
    if len(argv) < 3:
        print(__doc__)
        return 2
    with open(argv[1], encoding="utf-8") as f:
        schema = json.load(f)
    validator_class = jsonschema.validators.validator_for(schema)
    validator_class.check_schema(schema)
    bad = 0
    for path in argv[2:]:
        with open(path, encoding="utf-8") as f:
            doc = json.load(f)
        errors = sorted(validator_class(schema).iter_errors(doc), key=lambda e: list(e.absolute_path))
        for e in errors:
            pointer = "/" + "/".join(str(p) for p in e.absolute_path)
            print(f"{path}: {pointer}: {e.message[:300]}")
        bad += len(errors)
        if not errors:
            print(f"{path}: valid ({validator_class.__name__})")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
