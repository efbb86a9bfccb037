"""The classifier on onnxruntime against torch: same answers on held-out frames, time per frame.

    python scripts/bench_onnx.py [--weights FILE] [--json-out runs/bench_onnx.json] [--repeats 300] [--quick]
                                 [--cpus native,haswell,nehalem,cortex-a72,cortex-a76] [--arm-root DIR] [--cpu-step 4]

Exports `--weights` (default: the shipped `.pt`) into a temporary folder with `hsi.vision.onnx_export`:
fp32, int8 static (what `hsi export --int8` writes) and, for comparison only, int8 dynamic
(`onnxruntime.quantization.quantize_dynamic`, weights only; activations quantised at run time).

Agreement, per person, on every held-out frame (`hsi.vision.training.people`: kojak's test
blocks, emojinator's held-out blocks, stes's own test files), each variant against torch's
classifier on the same frames through `predict_batch` (pipeline, network, reject rule):
"label" is the share whose model label (`Prediction.raw`) equals torch's, "command" the share
whose command (`Prediction.gesture`, after the reject rule) does; |d conf| is |the variant's
probability of torch's label - torch's confidence| (max and median), |d prob| the largest
difference of any class's probability.

int8 on other CPUs (`--cpus`): onnxruntime's int8 kernels differ by CPU (MLAS picks them at run
time from CPUID: AVX2 without VNNI multiplies uint8 activations by int8 weights with a
saturating 16-bit pair sum, VNNI and ARM's NEON/dot-product kernels sum exactly), so the int8
copy's answers are measured on each kernel path the machine can reach: this CPU, and where
`qemu-x86_64` / `qemu-aarch64` are installed (qemu-user: CPUID and the instructions are the
emulated CPU's), x86-64 with AVX2 and no VNNI (Haswell), x86-64 without AVX (Nehalem), the
Raspberry Pi 4's Cortex-A72 and the Pi 5's Cortex-A76 (through `--arm-root`: a folder with an
aarch64 Python 3 and, under `site/`, numpy and onnxruntime for it; docs/recognition.md, "Measuring
the int8 kernel paths yourself", says how to make one). Each path runs the same model inputs
(every `--cpu-step`-th held-out frame, the pipeline run once here) through onnxruntime in a
process of its own, with onnxruntime's default session and with `OnnxGestureClassifier`'s
(`hsi.vision.onnx_session.SESSION_CONFIG`); its logits go through the same softmax and reject rule and are compared with torch's answers.

Latency, one thread each (torch: `torch.set_num_threads(1)`, the frozen network `predict` uses;
onnxruntime: intra- and inter-op threads 1), median over `--repeats` calls, the variants
interleaved call by call so that a busy machine slows each alike: "network" is batch 1 on an
80x80 input alone, "predict" the whole `predict` of a held-out kojak frame (640x576: pipeline +
network + rule). Prints tables and writes JSON.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import onnxruntime
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from hsi.sources import read_image  # noqa: E402
from hsi.vision.classifier import GestureClassifier  # noqa: E402
from hsi.vision.onnx_classifier import OnnxGestureClassifier  # noqa: E402
from hsi.vision.onnx_session import SESSION_CONFIG  # noqa: E402
from hsi.vision.onnx_export import export_onnx  # noqa: E402
from hsi.vision.prediction import predictions, softmax  # noqa: E402
from hsi.vision.training.people import available_sets  # noqa: E402
from tables import table as _table  # noqa: E402  (scripts/tables.py)


def dynamic_int8(fp32: Path, out: Path) -> Path:
    """int8 dynamic quantisation of the fp32 file (weights int8, activation ranges at run time)."""
    from onnxruntime.quantization import QuantType, quantize_dynamic
    from onnxruntime.quantization.shape_inference import quant_pre_process

    from hsi.vision.onnx_export import set_metadata

    pre = out.with_name(out.stem + ".pre.onnx")
    quant_pre_process(str(fp32), str(pre), skip_symbolic_shape=True)  # as for the static one
    quantize_dynamic(str(pre), str(out), weight_type=QuantType.QInt8)
    meta = dict(OnnxGestureClassifier.load(fp32).metadata)
    set_metadata(out, meta | {"quantization": "int8 dynamic (weights int8 per tensor, activations at run time)"})
    return out


def predict_all(clf, frames: list[np.ndarray], batch: int = 64) -> list:
    return [p for i in range(0, len(frames), batch) for p in clf.predict_batch(frames[i : i + batch])]


def agreement(ref: list, got: list) -> dict:
    """How `got` (Predictions) agrees with `ref` (torch's) on the same frames."""
    d_conf = np.array([abs(g.probs[r.raw] - r.confidence) for r, g in zip(ref, got)])
    d_prob = max(abs(g.probs[k] - r.probs[k]) for r, g in zip(ref, got) for k in r.probs)
    label = [r.raw == g.raw for r, g in zip(ref, got)]
    differ = [{"torch": [r.raw, round(r.confidence, 3), r.gesture],
               "variant": [g.raw, round(g.confidence, 3), g.gesture]}
              for r, g in zip(ref, got) if r.raw != g.raw or r.gesture != g.gesture]
    return {"n": len(ref), "label_equal": float(np.mean(label)),
            "command_equal": float(np.mean([r.gesture == g.gesture for r, g in zip(ref, got)])),
            "label_differs": int(len(label) - sum(label)),
            "max_abs_dconf": float(d_conf.max()), "median_abs_dconf": float(np.median(d_conf)),
            "max_abs_dprob": float(d_prob),
            "differences": differ}  # [label, confidence, command] of each frame where either differs


# Runs in a process of its own on the CPU under test (maybe emulated, maybe aarch64): numpy and
# onnxruntime only. argv: model, inputs .npy, logits .npy out, session config entries (JSON).
WORKER = """
import json, sys
import numpy as np
import onnxruntime as ort
model, inputs, out, entries = sys.argv[1:5]
opts = ort.SessionOptions()
opts.intra_op_num_threads = opts.inter_op_num_threads = 1
opts.execution_mode = ort.ExecutionMode.ORT_SEQUENTIAL
opts.graph_optimization_level = ort.GraphOptimizationLevel.ORT_ENABLE_ALL
for k, v in json.loads(entries).items():
    opts.add_session_config_entry(k, v)
s = ort.InferenceSession(model, sess_options=opts, providers=["CPUExecutionProvider"])
x = np.load(inputs)
np.save(out, np.concatenate([s.run(None, {s.get_inputs()[0].name: x[i:i + 64]})[0] for i in range(0, len(x), 64)]))
print(ort.__version__)
"""

CPUS = {  # name: (what it stands for, emulator, its -cpu; no emulator: this machine as it is)
    "native": ("this machine's CPU", None, None),
    "haswell": ("x86-64 with AVX2, no VNNI (qemu -cpu Haswell)", "qemu-x86_64", "Haswell"),
    "nehalem": ("x86-64 without AVX (SSE4.2; qemu -cpu Nehalem)", "qemu-x86_64", "Nehalem"),
    "cortex-a72": ("Raspberry Pi 4 (aarch64 NEON, no dot product; qemu -cpu cortex-a72)", "qemu-aarch64", "cortex-a72"),
    "cortex-a76": ("Raspberry Pi 5 (aarch64 NEON with dot product; qemu -cpu cortex-a76)", "qemu-aarch64", "cortex-a76"),
}


def cpu_flags() -> str:
    """This CPU's model and the SIMD flags that pick onnxruntime's int8 kernels (Linux)."""
    try:
        info = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or platform.machine()
    model = next((line.split(":", 1)[1].strip() for line in info.splitlines() if line.startswith("model name")), "?")
    flags = next((line.split(":", 1)[1].split() for line in info.splitlines() if line.startswith("flags")), [])
    simd = [f for f in flags if f in ("avx2", "avx512f", "avx512_vnni", "avx_vnni", "amx_int8")]
    return f"{model} ({', '.join(simd) or 'no AVX2'})"


def worker_command(cpu: str, arm_root: Path | None) -> tuple[list[str], dict] | str:
    """How to start a Python with numpy and onnxruntime on `cpu` (argv prefix, environment), or
    why this machine cannot (no emulator, no aarch64 Python)."""
    _, emulator, model = CPUS[cpu]
    if emulator is None:
        return [sys.executable], dict(os.environ)
    if shutil.which(emulator) is None:
        return f"needs {emulator} (apt-get install qemu-user)"
    if emulator == "qemu-x86_64":
        return [emulator, "-cpu", model, sys.executable], dict(os.environ)
    python = next(iter(sorted((arm_root / "usr" / "bin").glob("python3.[0-9]*"))), None) if arm_root else None
    if python is None:
        return "needs --arm-root (an aarch64 Python, numpy and onnxruntime: docs/recognition.md)"
    env = {"PATH": os.environ["PATH"], "PYTHONPATH": str(arm_root / "site")}
    return [emulator, "-L", str(arm_root), "-cpu", model, str(python)], env


def kernel_paths(model: Path, x: np.ndarray, geoms: list, ref: list, reject, cpus: list[str], arm_root: Path | None,
                 work: Path) -> dict:
    """The int8 model's answers on `x` on each CPU of `cpus`, with onnxruntime's default session
    and with OnnxGestureClassifier's config entries, against torch's predictions `ref`."""
    np.save(work / "x.npy", np.ascontiguousarray(x, np.float32))
    out: dict = {}
    exact = None  # the first path's logits with our entries: the others are compared with it too
    for cpu in cpus:
        cmd = worker_command(cpu, arm_root)
        if isinstance(cmd, str):
            out[cpu] = {"what": CPUS[cpu][0], "skipped": cmd}
            continue
        argv, env = cmd
        out[cpu] = {"what": CPUS[cpu][0] if cpu != "native" else cpu_flags(), "frames": len(x)}
        for session, entries in (("default", {}), ("hsi", SESSION_CONFIG)):
            t = time.perf_counter()
            p = subprocess.run([*argv, "-c", WORKER, str(model), str(work / "x.npy"), str(work / "logits.npy"), json.dumps(entries)],
                               capture_output=True, text=True, env=env, timeout=3600)
            if p.returncode != 0:
                out[cpu][session] = {"error": p.stderr.strip().splitlines()[-1] if p.stderr.strip() else f"exit {p.returncode}"}
                continue
            logits = np.load(work / "logits.npy")
            exact = logits if exact is None and session == "hsi" else exact
            r = agreement(ref, predictions(softmax(logits), geoms, reject))
            r["max_abs_dlogit_vs_first_hsi"] = None if exact is None else float(np.abs(logits - exact).max())
            r["seconds"] = time.perf_counter() - t
            r["onnxruntime"] = p.stdout.strip()
            out[cpu][session] = r
    return out


def latency(fns: dict, args: list, repeats: int) -> dict:
    """Median ms per call of each fn, called in turn on the same argument (interleaved), after warm-up."""
    for fn in fns.values():
        for a in args[:10]:
            fn(a)
    ts = {k: [] for k in fns}
    for i in range(repeats):
        a = args[i % len(args)]
        for k, fn in fns.items():
            t = time.perf_counter()
            fn(a)
            ts[k].append(time.perf_counter() - t)
    return {k: float(np.median(v)) * 1e3 for k, v in ts.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--weights", type=Path, default=None, help="torch weights (default: the shipped ones)")
    ap.add_argument("--json-out", type=Path, default=ROOT / "runs" / "bench_onnx.json")
    ap.add_argument("--repeats", type=int, default=300, help="latency: calls per variant")
    ap.add_argument("--quick", action="store_true", help="about 100 frames per person, 60 calls (a smoke run)")
    ap.add_argument("--cpus", default=",".join(CPUS),
                    help=f"int8 kernel paths to measure, of {', '.join(CPUS)} ('' for none)")
    ap.add_argument("--arm-root", type=Path, default=None, help="aarch64 root: usr/bin/python3.X and site/ (numpy, onnxruntime)")
    ap.add_argument("--cpu-step", type=int, default=4, help="kernel paths: every n-th held-out frame (emulation is slow)")
    a = ap.parse_args(argv)
    torch.set_num_threads(1)
    ref_clf = GestureClassifier.load(a.weights, threads=1)
    sets = available_sets()
    unknown = [c for c in filter(None, a.cpus.split(",")) if c not in CPUS]
    if unknown:
        ap.error(f"unknown --cpus {unknown}; known: {', '.join(CPUS)}")
    result: dict = {"weights": str(ref_clf.path), "machine": cpu_flags(),
                    "cpus": os.cpu_count(), "load_average": os.getloadavg()[0], "threads": 1,
                    "torch": torch.__version__, "onnxruntime": onnxruntime.__version__}
    with tempfile.TemporaryDirectory(prefix="hsi-bench-onnx-") as d:
        t = time.perf_counter()
        exported = export_onnx(ref_clf.path, Path(d) / "g.onnx", int8=True)
        result["export"] = exported | {"seconds": time.perf_counter() - t}
        paths = {"fp32": Path(exported["fp32"]["path"]), "int8 static": Path(exported["int8"]["path"])}
        paths["int8 dynamic"] = dynamic_int8(paths["fp32"], Path(d) / "g.dyn.onnx")
        clfs = {k: OnnxGestureClassifier.load(p, threads=1) for k, p in paths.items()}
        result["bytes"] = {"torch .pt (fp16)": ref_clf.path.stat().st_size} | {k: p.stat().st_size
                                                                              for k, p in paths.items()}

        result["agreement"] = {}
        rows = []
        held: list = []  # (frame, torch's prediction) of every held-out frame, for the kernel paths
        for ps in sets:
            samples = ps.split.test[:: max(1, len(ps.split.test) // 100)] if a.quick else ps.split.test
            frames = [read_image(s.path) for s in samples]
            ref = predict_all(ref_clf, frames)
            held += list(zip(frames, ref))
            result["agreement"][ps.name] = {}
            for k, clf in clfs.items():
                r = agreement(ref, predict_all(clf, frames))
                result["agreement"][ps.name][k] = r
                rows.append([ps.name, k, r["n"], f"{100 * r['label_equal']:.2f}", f"{100 * r['command_equal']:.2f}",
                             f"{r['max_abs_dconf']:.2g}", f"{r['median_abs_dconf']:.2g}", f"{r['max_abs_dprob']:.2g}"])
        _table("agreement with torch on held-out frames", ["person", "variant", "frames", "label = %", "command = %",
                                                           "max |d conf|", "median |d conf|", "max |d prob|"], rows)
        print("frames where label or command differ ([label, confidence, command], torch vs the variant):")
        for ps_name, by in result["agreement"].items():
            for k, r in by.items():
                for x in r["differences"]:
                    print(f"  {ps_name}, {k}: {x['torch']} vs {x['variant']}")

        cpus = list(filter(None, a.cpus.split(",")))
        if cpus:
            frames, ref = zip(*held[:: a.cpu_step])
            x, geoms = clfs["int8 static"].analyse(list(frames))
            measured = kernel_paths(paths["int8 static"], x, geoms, list(ref), clfs["int8 static"].reject, cpus, a.arm_root,
                                    Path(d))
            result["int8_kernel_paths"] = {"frames_step": a.cpu_step, "hsi_session_config": SESSION_CONFIG} | measured
            rows = []
            for cpu, r in measured.items():
                if "skipped" in r:
                    rows.append([cpu, "-", "-", "-", "-", "-", "-", f"skipped: {r['skipped']}"])
                    continue
                for session in ("default", "hsi"):
                    g = r[session]
                    if "error" in g:
                        rows.append([cpu, session, "-", "-", "-", "-", "-", f"error: {g['error']}"])
                        continue
                    d = g["max_abs_dlogit_vs_first_hsi"]
                    rows.append([cpu, session, g["n"], f"{100 * g['label_equal']:.2f}", f"{100 * g['command_equal']:.2f}",
                                 f"{g['max_abs_dprob']:.2g}", "-" if d is None else f"{d:.2g}",
                                 f"{r['what']}, onnxruntime {g['onnxruntime']}"])
            _table(f"int8 static on each kernel path, against torch (every {a.cpu_step}th held-out frame; session "
                   f"'default': onnxruntime's, 'hsi': with {SESSION_CONFIG})",
                   ["cpu", "session", "frames", "label = %", "command = %", "max |d prob|", "max |d logit| vs first hsi",
                    "what"], rows)

        repeats = 60 if a.quick else a.repeats
        kojak = next(ps for ps in sets if ps.name == "kojak")
        frames = [read_image(s.path) for s in kojak.split.test[::4]]
        xs = [ref_clf.inputs([f]).numpy() for f in frames]
        net = latency({"torch": ref_clf.logits} | {k: c.logits for k, c in clfs.items()}, xs, repeats)
        whole = latency({"torch": ref_clf.predict} | {k: c.predict for k, c in clfs.items()}, frames, repeats)
        result["latency_ms"] = {"network": net, "predict": whole, "repeats": repeats,
                                "frame_shape": list(frames[0].shape), "input_size": ref_clf.input_size}
    _table(f"latency per frame, one thread, median of {repeats} (ms; load average {result['load_average']:.2f} "
           f"on {result['cpus']} CPUs)", ["variant", "network (1x1x80x80)", f"whole predict ({frames[0].shape[1]}x"
                                         f"{frames[0].shape[0]} frame)", "file KiB"],
           [[k, f"{net[k]:.3f}", f"{whole[k]:.3f}",
             f"{result['bytes']['torch .pt (fp16)' if k == 'torch' else k] / 1024:.0f}"] for k in net])
    a.json_out.parent.mkdir(parents=True, exist_ok=True)
    a.json_out.write_text(json.dumps(result, indent=2, default=str) + "\n")
    print(f"\nwrote {a.json_out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
