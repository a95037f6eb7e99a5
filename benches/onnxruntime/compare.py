#!/usr/bin/env python3
"""cb-core against ONNX Runtime on the same two compressors, at batch 1, one thread.

    pip install onnxruntime onnx numpy
    python3 benches/onnxruntime/compare.py [--out out/peers/onnxruntime.json]

One run does both sides:
1. `cargo run --release -p cb-core --example peer_export` writes the paper's
   Atari compressor and the small onboard one (seeded random weights, the
   ones `cargo bench -p cb-core` uses), a test observation, cb-core's
   posterior on it, and cb-core's time per forward pass at every kernel level
   this machine runs.
2. This script builds the same networks as ONNX graphs (input normalisation,
   convolutions, activations, the mu and sigma heads, softplus and the KL
   bonus), checks ONNX Runtime's outputs against cb-core's, and times ONNX
   Runtime the same way: one intra-op and one inter-op thread, sequential
   execution, every graph optimisation, the best over R repeats of the mean
   over P passes.

With `--tract`, the same ONNX graphs also run in tract (a Rust ONNX
runtime, `benches/tract`, built on first use), checked and timed the same
way, in the same run.

It prints a table (time per pass, GMAC/s, the fraction of one core's AVX-512
f32 peak: 2 FMA ports x 16 lanes = 32 MACs per cycle with AVX-512, 2 x 8 =
16 with AVX2 only, at --ghz) and writes
the JSON result atomically.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def fail(msg):
    print(f"error: {msg}", file=sys.stderr)
    sys.exit(1)


try:
    import numpy as np
    import onnx
    from onnx import TensorProto, helper, numpy_helper
    import onnxruntime as ort
except ImportError as e:
    fail(f"{e.name} is missing: pip install onnxruntime onnx numpy")


def cpuinfo(field):
    """The value of the first `field` line of /proc/cpuinfo (None if unreadable)."""
    try:
        for line in open("/proc/cpuinfo"):
            if line.startswith(field):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return None


def peak_macs_per_cycle():
    """One core's f32 multiply-accumulates per cycle: 2 FMA ports x 16 lanes
    if /proc/cpuinfo lists avx512f, otherwise 2 x 8 (AVX2)."""
    return 32 if "avx512f" in (cpuinfo("flags") or "").split() else 16


def cpu_ghz():
    """The first 'cpu MHz' of /proc/cpuinfo, in GHz (None if unreadable)."""
    mhz = cpuinfo("cpu MHz")
    try:
        return float(mhz) / 1000.0 if mhz else None
    except ValueError:
        return None


def build_graph(m, weights):
    """The ONNX graph of one exported model: obs [1, C, H, W] -> mu, sigma, bonus."""
    tensors = {t["name"]: t for t in m["tensors"]}

    def tensor(name):
        t = tensors[name]
        n = int(np.prod(t["shape"]))
        return weights[t["offset"] : t["offset"] + n].reshape(t["shape"])

    inp = m["architecture"]["input"]
    shape = [1, inp["channels"], inp["height"], inp["width"]]
    clip = float(m["preprocess"]["clip"])
    inits, nodes = [], []

    def init(name, value):
        inits.append(numpy_helper.from_array(np.asarray(value, dtype=np.float32), name))
        return name

    init("mean", tensor("input.mean").reshape(shape))
    init("std", tensor("input.std").reshape(shape))
    init("clip_lo", np.float32(-clip))
    init("clip_hi", np.float32(clip))
    nodes += [
        helper.make_node("Sub", ["obs", "mean"], ["centred"]),
        helper.make_node("Div", ["centred", "std"], ["scaled"]),
        helper.make_node("Clip", ["scaled", "clip_lo", "clip_hi"], ["x0"]),
    ]
    cur, flat = "x0", False
    for i, layer in enumerate(m["architecture"]["layers"]):
        out = f"x{i + 1}"
        if layer == "Flatten":
            nodes.append(helper.make_node("Flatten", [cur], [out], axis=1))
            flat = True
        elif "Conv2d" in layer:
            c = layer["Conv2d"]
            w, b = init(f"w{i}", tensor(f"layers.{i}.weight")), init(f"b{i}", tensor(f"layers.{i}.bias"))
            p = c["padding"]
            nodes.append(
                helper.make_node(
                    "Conv", [cur, w, b], [out], kernel_shape=c["kernel"], strides=c["stride"],
                    pads=[p[0], p[1], p[0], p[1]],
                )
            )
        elif "Dense" in layer:
            if not flat:
                nodes.append(helper.make_node("Flatten", [cur], [f"{out}_flat"], axis=1))
                cur = f"{out}_flat"
                flat = True
            w, b = init(f"w{i}", tensor(f"layers.{i}.weight")), init(f"b{i}", tensor(f"layers.{i}.bias"))
            nodes += [
                helper.make_node("MatMul", [cur, w], [f"{out}_mm"]),
                helper.make_node("Add", [f"{out}_mm", b], [out]),
            ]
        elif "Activation" in layer:
            act = layer["Activation"]
            if act == "Relu":
                nodes.append(helper.make_node("Relu", [cur], [out]))
            elif act == "Identity":
                nodes.append(helper.make_node("Identity", [cur], [out]))
            elif isinstance(act, dict) and "LeakyRelu" in act:
                nodes.append(helper.make_node("LeakyRelu", [cur], [out], alpha=float(act["LeakyRelu"]["slope"])))
            else:
                fail(f"activation {act} is not exported")
        else:
            fail(f"layer {layer} is not exported")
        cur = out
    if not flat:
        nodes.append(helper.make_node("Flatten", [cur], ["features"], axis=1))
        cur = "features"
    for head in ("mu", "sigma"):
        w, b = init(f"{head}_w", tensor(f"compressor.{head}.weight")), init(f"{head}_b", tensor(f"compressor.{head}.bias"))
        nodes += [
            helper.make_node("MatMul", [cur, w], [f"{head}_mm"]),
            helper.make_node("Add", [f"{head}_mm", b], [f"{head}_raw"]),
        ]
    init("half", np.float32(0.5))
    init("one", np.float32(1.0))
    init("two", np.float32(2.0))
    nodes += [
        helper.make_node("Identity", ["mu_raw"], ["mu"]),
        helper.make_node("Softplus", ["sigma_raw"], ["sigma"]),
        # KL = 0.5 sum(mu^2 + sigma^2 - 2 ln sigma - 1)
        helper.make_node("Mul", ["mu", "mu"], ["mu2"]),
        helper.make_node("Mul", ["sigma", "sigma"], ["s2"]),
        helper.make_node("Log", ["sigma"], ["ls"]),
        helper.make_node("Mul", ["ls", "two"], ["ls2"]),
        helper.make_node("Add", ["mu2", "s2"], ["t1"]),
        helper.make_node("Sub", ["t1", "ls2"], ["t2"]),
        helper.make_node("Sub", ["t2", "one"], ["t3"]),
        helper.make_node("ReduceSum", ["t3"], ["t4"], keepdims=0),
        helper.make_node("Mul", ["t4", "half"], ["bonus"]),
    ]
    k = m["architecture"]["heads"]["latent"]
    graph = helper.make_graph(
        nodes,
        m["name"],
        [helper.make_tensor_value_info("obs", TensorProto.FLOAT, shape)],
        [
            helper.make_tensor_value_info("mu", TensorProto.FLOAT, [1, k]),
            helper.make_tensor_value_info("sigma", TensorProto.FLOAT, [1, k]),
            helper.make_tensor_value_info("bonus", TensorProto.FLOAT, []),
        ],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    onnx.checker.check_model(model)
    return model, shape


def time_ort(sess, feed, repeats, passes):
    best = float("inf")
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(passes):
            sess.run(None, feed)
        best = min(best, (time.perf_counter() - t) / passes)
    return best


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=str(ROOT / "out/peers/onnxruntime.json"), help="result JSON (written atomically)")
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats, best kept (default 5)")
    ap.add_argument("--passes", type=int, default=300, help="forward passes per repeat (default 300)")
    ap.add_argument("--ghz", type=float, default=cpu_ghz(), help="core clock for the peak fraction (default: /proc/cpuinfo)")
    ap.add_argument("--tract", action="store_true", help="also time tract (builds benches/tract)")
    a = ap.parse_args()
    PEAK = peak_macs_per_cycle()
    if a.repeats < 1 or a.passes < 1:
        fail("--repeats and --passes must be at least 1")
    with tempfile.TemporaryDirectory() as tmp:
        cmd = ["cargo", "run", "--release", "-q", "-p", "cb-core", "--example", "peer_export", "--",
               tmp, "--repeats", str(a.repeats), "--passes", str(a.passes)]
        r = subprocess.run(cmd, cwd=ROOT)
        if r.returncode != 0:
            fail(f"{' '.join(cmd)} failed ({r.returncode})")
        doc = json.load(open(Path(tmp) / "peer.json"))
        rows, listed = [], []
        for m in doc["models"]:
            weights = np.fromfile(Path(tmp) / m["weights"], dtype="<f4")
            model, shape = build_graph(m, weights)
            so = ort.SessionOptions()
            so.intra_op_num_threads = 1
            so.inter_op_num_threads = 1
            so.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
            so.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
            sess = ort.InferenceSession(model.SerializeToString(), so, providers=["CPUExecutionProvider"])
            obs = np.asarray(m["observation"], dtype=np.float32).reshape(shape)
            feed = {"obs": obs}
            mu, sigma, bonus = sess.run(None, feed)
            ref = m["cb_core"]
            diff = {
                "mu": float(np.max(np.abs(mu.ravel() - np.asarray(ref["mu"], dtype=np.float32)))),
                "sigma": float(np.max(np.abs(sigma.ravel() - np.asarray(ref["sigma"], dtype=np.float32)))),
                "bonus": float(abs(float(bonus) - ref["bonus"])),
            }
            if not all(d < 1e-3 for d in diff.values()):
                fail(f"{m['name']}: ONNX Runtime and cb-core disagree: {diff}")
            ort_s = time_ort(sess, feed, a.repeats, a.passes)
            if a.tract:
                name = m["name"]
                onnx.save(model, str(Path(tmp) / f"{name}.onnx"))
                obs.astype("<f4").tofile(Path(tmp) / f"{name}.input.bin")
                np.concatenate([np.asarray(ref["mu"], dtype="<f4"), np.asarray(ref["sigma"], dtype="<f4"),
                                np.asarray([ref["bonus"]], dtype="<f4")]).tofile(Path(tmp) / f"{name}.expected.bin")
                listed.append({"name": name, "shape": shape})
            rows.append({
                "model": m["name"], "macs": m["macs"], "params": m["params"],
                "max_abs_difference": diff,
                "seconds_per_pass": {"onnxruntime": ort_s, **{f"cb-core {k}": v for k, v in ref["seconds_per_pass"].items()}},
            })
        if a.tract:
            json.dump({"models": listed}, open(Path(tmp) / "models.json", "w"))
            cmd = ["cargo", "run", "--release", "-q", "--manifest-path", str(ROOT / "benches/tract/Cargo.toml"), "--",
                   tmp, str(a.repeats), str(a.passes)]
            r = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
            if r.returncode != 0:
                fail(f"{' '.join(cmd)} failed ({r.returncode}):\n{r.stderr}")
            tract = json.loads(r.stdout.strip().splitlines()[-1])
            for row in rows:
                t = tract[row["model"]]
                if t["max_abs_difference"] >= 1e-3:
                    fail(f"{row['model']}: tract and cb-core disagree by {t['max_abs_difference']}")
                row["seconds_per_pass"]["tract"] = t["seconds_per_pass"]
                row["max_abs_difference_tract"] = t["max_abs_difference"]
    result = {
        "onnxruntime": ort.__version__, "numpy": np.__version__, "threads": 1,
        "repeats": a.repeats, "passes": a.passes, "ghz": a.ghz,
        "peak_macs_per_cycle": PEAK, "models": rows,
    }
    print(f"ONNX Runtime {ort.__version__}, one thread; best of {a.repeats} x {a.passes} passes; "
          f"peak = {PEAK} MACs/cycle at {a.ghz} GHz")
    print("| model | MACs | runtime | us per pass | GMAC/s | of peak | vs ONNX Runtime |")
    print("| --- | ---: | --- | ---: | ---: | ---: | ---: |")
    for r in rows:
        base = r["seconds_per_pass"]["onnxruntime"]
        for who, s in r["seconds_per_pass"].items():
            g = r["macs"] / s / 1e9
            peak = f"{g / (PEAK * a.ghz):.0%}" if a.ghz else "-"
            print(f"| {r['model']} | {r['macs']:,} | {who} | {s * 1e6:.1f} | {g:.1f} | {peak} | {s / base:.2f}x |")
    out = Path(a.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_path = tempfile.mkstemp(dir=out.parent, prefix=out.name, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(result, f, indent=1)
        f.write("\n")
    os.replace(tmp_path, out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
