"""The figures of one benchmark run as JSON, the schema bench/run reads from every bench (the
same as bench/figures_json.h):
  {"bench": name, "figures": [{"name", "value", "unit", "target", "target_op", "met"}],
   "params": {...}}"""

import json
import math


class Figures:
    def __init__(self, bench):
        self.doc = {"bench": bench, "figures": [], "params": {}}

    def add(self, name, value, unit, target=None, op=None):
        value = float(value)
        f = {"name": name, "value": value if math.isfinite(value) else None, "unit": unit,
             "target": None, "target_op": None, "met": None}
        if target is not None and op in (">=", "<="):
            f.update(target=target, target_op=op,
                     met=value >= target if op == ">=" else value <= target)
        self.doc["figures"].append(f)

    def param(self, key, value):
        self.doc["params"][key] = value

    def write(self, path):
        with open(path, "w") as out:
            json.dump(self.doc, out, indent=1)
            out.write("\n")
