#!/usr/bin/env bash
# Which ONNX operators and opsets each engine runs: one tiny model per common operator and
# opset (scripts/make_op_models.py), each checked by air_hloc_check_model with every engine
# it was built with, as a markdown table (docs/onnx.md).
#
#   scripts/onnx_op_support.sh CHECK_MODEL [DIR]
#     CHECK_MODEL: the air_hloc_check_model binary (a build with ONNX Runtime gives both
#     columns: scripts/check_onnxruntime.sh); DIR: where the models and logs go (default: a
#     temporary folder).
#
# A cell: ok (runs; where both engines run, their outputs agree within 1e-4 of the largest
# value, or of 1 where that is smaller), ok≠ (cv::dnn runs it but its output differs from
# ONNX Runtime's), load ✗ / run ✗ (the engine refuses it, with its message below the
# table), n/b (engine not built); one value for all the opsets, or one per opset.
set -euo pipefail
ROOT="$(cd "$(dirname "$0")/.." && pwd)"
[ $# -ge 1 ] || { echo "usage: $0 CHECK_MODEL [DIR]" >&2; exit 2; }
CHECK="$(realpath "$1")"
DIR="${2:-$(mktemp -d /tmp/air_hloc_op_support.XXXXXX)}"
mkdir -p "$DIR/logs"
/usr/bin/python3 "$ROOT/scripts/make_op_models.py" --out "$DIR" --list >"$DIR/models.tsv"
while IFS=$'\t' read -r _ _ file; do
  "$CHECK" "$DIR/$file" --config "$DIR/op.cfg" >"$DIR/logs/$file.txt" 2>&1 || true
done <"$DIR/models.tsv"

/usr/bin/python3 - "$DIR" <<'EOF'
import collections, re, sys
d = sys.argv[1]
rows = collections.OrderedDict()
reasons = collections.OrderedDict()  # (operator, engine, message): opsets


def sections(text):
    out, name = {}, None
    for line in text.splitlines():
        m = re.match(r"engine (opencv|onnxruntime)", line)
        if m:
            name = m.group(1)
            out[name] = [line]
        elif line.startswith("compare"):
            out.setdefault("compare", []).append(line)
        elif name:
            out[name].append(line)
    return out


def status(lines):
    if lines is None or "not built" in lines[0]:
        return "n/b", None
    text = "\n".join(lines)
    if "run: ok" in text:
        return "ok", None
    stage = "load" if "load: FAILED" in text else "run"
    message = " ".join(l.strip() for l in text.split("FAILED", 1)[1].splitlines()).strip()
    # OpenCV's message: the node, and its innermost "error: (...) what in function 'where'".
    node = re.findall(r"Node \[([^\]]*)\]", message)
    found = re.findall(r"error: \(([^)]*)\) ?(.*?) ?in function '([^']*)'", message)
    if found:
        what, where = found[-1][1], re.sub(r"\(.*", "", found[-1][2]).split("::")[-1]
        if not what:  # then OpenCV says it after the function, if at all
            what = message.rsplit("in function", 1)[1].split("'", 2)[-1].strip(" >:")
            what = re.sub(r"(\s|>)+", " ", what)
        message = "%s`%s` in %s" % (node[-1] + ": " if node else "", what, where)
    return stage + " ✗", message[:200]


def agree(compare):
    for line in compare or []:
        m = re.search(r"= ([^,]+), max \|value\| = (\S+)", line)
        if not m or float(m.group(1)) > 1e-4 * max(float(m.group(2)), 1.0):
            return False
    return True


for line in open(d + "/models.tsv"):
    op, opset, file = line.rstrip("\n").split("\t")
    opset = int(opset)
    s = sections(open("%s/logs/%s.txt" % (d, file)).read())
    cv, cv_why = status(s.get("opencv"))
    ort, ort_why = status(s.get("onnxruntime"))
    if cv == "ok" and ort == "ok" and not agree(s.get("compare")):
        cv = "ok≠"
    rows.setdefault(op, {})[opset] = (cv, ort)
    for engine, why in (("cv::dnn", cv_why), ("onnxruntime", ort_why)):
        if why:
            reasons.setdefault((op, engine, why), []).append(opset)


def cell(results):
    # One value where every opset gives it, else opset by opset.
    if len(set(results.values())) == 1:
        return next(iter(results.values()))
    return ", ".join("%d: %s" % (o, v) for o, v in sorted(results.items()))


print("| operator | opsets | cv::dnn | ONNX Runtime |")
print("|---|---|---|---|")
for op, cells in rows.items():
    print("| %s | %s | %s | %s |" % (op, ", ".join(str(o) for o in sorted(cells)),
                                     cell({o: v[0] for o, v in cells.items()}),
                                     cell({o: v[1] for o, v in cells.items()})))
n = sum(len(c) for c in rows.values())
count = lambda engine, value: sum(v[engine] == value for c in rows.values() for v in c.values())
print("\n%d models. cv::dnn runs %d, %d of them with outputs that differ from ONNX Runtime's "
      "(ok≠); ONNX Runtime runs %d." % (n, count(0, "ok") + count(0, "ok≠"), count(0, "ok≠"),
                                        count(1, "ok")))
if reasons:
    print("\nThe engines' messages where they refuse a model:\n")
    for (op, engine, why), opsets_of in reasons.items():
        print("- %s (opset %s), %s: %s" % (op, ", ".join(map(str, opsets_of)), engine, why))
EOF
