"""Benchmark tirbc's fused D2Q9 step against this machine's memory bandwidth (and a peer).

    python scripts/bench_lbm.py [--sizes 256 1024 2048] [--threads N] [--repeats 5]
                                [--peer lbmpy] [--peer-env DIR] [--no-f64]

Measures MLUPS (million lattice-node updates per second) of ``FluidSolver.step()`` on a fully
periodic n x n lattice at rest with a small perturbation (tau = 0.8), in f32 and f64, each
precision in a process of its own (Taichi fixes it at start-up): the default in-place (AA)
step (``mlups_*``, ``ratio_vs_lbmpy*``) and the two-array pull step beside it
(``mlups_pull_*``, ``ratio_pull_vs_lbmpy*``).

The bound. A node update reads 9 populations and writes 9: 72 bytes in f32, 144 in f64 (two
buffers; in place, the same bytes on one array, whose writes land on lines just read, so an
in-place step can pass this bound). The bound is the fastest pure data movement measured in the same run, converted to
updates per second by those byte counts:

* ``C copy``: a copy loop in C (compiled here with the system's C compiler, ``-O3 -march=native
  -fopenmp``, on the same threads) between two arrays as large as the lattice's two population
  buffers, so that it sees the same level of the memory hierarchy (2048^2 in f32 is 302 MB,
  inside this machine's 504 MB L3); skipped if no C compiler is found;
* ``Taichi copy`` and ``numpy copy``: one 512 MiB array into another, a Taichi kernel and numpy's
  copy (one thread);
* ``stream-only``: the step's own loops, reads and writes with the collision taken out (what
  Taichi's code generation allows for the data movement alone).

The fraction of the bound is MLUPS / bound at the same size. With ``--peer lbmpy`` the script
creates a virtual environment (``--peer-env``, default ``~/.cache/tirbc/peer-lbmpy``) with lbmpy
installed (never a dependency of tirbc), and times lbmpy's generated, vectorised D2Q9 BGK kernels
(``scripts/peer_lbmpy.py``) on the same sizes, precision and threads, one repeat of each in turn
with tirbc's, so that all see the same machine state: lbmpy's default two-array pull kernel (the
same streaming and memory traffic as tirbc's step; ``ratio_vs_lbmpy_*``), its in-place AA
kernel, its fastest (one array; ``ratio_vs_lbmpy_aa_*``), and the pull kernel built without SIMD
options, as lbmpy builds it unless asked (``ratio_vs_lbmpy_scalar_*``). Timings are medians over ``--repeats``.
The last line printed is one JSON object.
"""

import argparse
import ctypes
import json
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tirbc.cpu import cpu_model

BYTES_PER_UPDATE = {"f32": 72, "f64": 144}
COPY_BYTES = 512 * 2**20  # each of the two arrays of the copy measurements
UPDATES_PER_REPEAT = 4e7
PEER_PACKAGES = ("lbmpy==2.0", "pystencils==2.0")
PEER_KERNELS = {  # name: (streaming pattern, SIMD); the first is the one ratio_vs_lbmpy_* uses
    "pull": ("pull", "auto"),  # lbmpy's default two-array pattern, vectorised
    "aa": ("aa", "auto"),  # its in-place pattern, its fastest
    "scalar": ("pull", "none"),  # two arrays, no SIMD options: what lbmpy builds unless asked
}
HERE = Path(__file__).resolve().parent
C_COPY = r"""
#include <stddef.h>
#include <omp.h>
void copy(const void *restrict a, void *restrict b, size_t bytes, int threads) {
    const float *x = a;
    float *y = b;
    size_t n = bytes / sizeof(float);
    #pragma omp parallel for schedule(static) num_threads(threads)
    for (size_t i = 0; i < n; i++) y[i] = x[i];
}
"""


def _steps(n: int) -> int:
    return max(2, int(UPDATES_PER_REPEAT // (n * n)))


def _seconds(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


# ---------------------------------------------------------------- the tirbc worker process
class Worker:
    """tirbc's side, in a child process: solvers and kernels built once, timed on request."""

    def __init__(self, precision: str, sizes: list[int], threads: int | None, arch: str):
        import taichi as ti

        from tirbc import runtime

        self.ti = ti
        self.info = runtime.init(arch, precision, threads=threads)
        self.precision = precision
        self.solvers = {n: self._solver(n, "aa") for n in sizes}
        self.pull = {n: self._solver(n, "pull") for n in sizes}
        self.stream_only = {n: self._stream_only_kernel(s) for n, s in self.pull.items()}
        count = COPY_BYTES // (4 if precision == "f32" else 8)
        self.a = ti.field(runtime.real(), shape=count)
        self.b = ti.field(runtime.real(), shape=count)
        a, b = self.a, self.b

        @ti.kernel
        def copy():
            for i in a:
                b[i] = a[i]

        self.copy = copy
        a.fill(1.0)
        self.a_np = np.ones(count, dtype=runtime.numpy_real())
        self.b_np = np.empty_like(self.a_np)
        self.host_copy = not self.info.is_gpu  # numpy's copy bounds a CPU run only
        for n in sizes:  # compile and touch every page once
            self.time_step(n)
            self.time_step(n, pull=True)
            self.time_stream_only(n)
        self.time_copy()

    def _solver(self, n: int, streaming: str):
        from tirbc.fluid import FluidConfig
        from tirbc.fluid.solver import FluidSolver
        from tirbc.lattice import W

        solver = FluidSolver(FluidConfig(nx=n, ny=n, tau=0.8, streaming=streaming))
        rng = np.random.default_rng(0)
        f = W[None, None, :] * (1.0 + 1e-3 * rng.standard_normal((n, n, 9)))
        solver.set_populations(f)
        return solver

    def _stream_only_kernel(self, solver):
        """The two-array step's loops, reads and writes with no collision between them."""
        ti = self.ti
        from tirbc.fluid.kernels import pulled

        n = solver.nx

        @ti.func
        def node(src: ti.template(), dst: ti.template(), x, y, xm, xp, ym, yp):
            for i in ti.static(range(9)):
                dst[x, y][i] = pulled(src, i, x, y, xm, xp, ym, yp)

        pair = solver.buffers.pair

        @ti.kernel
        def stream_rows(s: ti.i32):
            src, dst = ti.static(pair(s))
            for y in range(n):
                ym, yp = (y + n - 1) % n, (y + 1) % n
                node(src, dst, 0, y, n - 1, 1, ym, yp)
                for x in range(1, n - 1):
                    node(src, dst, x, y, x - 1, x + 1, ym, yp)
                node(src, dst, n - 1, y, n - 2, 0, ym, yp)

        @ti.kernel
        def stream_nodes(s: ti.i32):
            src, dst = ti.static(pair(s))
            for x, y in ti.ndrange(n, n):
                node(src, dst, x, y, (x + n - 1) % n, (x + 1) % n, (y + n - 1) % n, (y + 1) % n)

        return stream_rows if solver.row_loops else stream_nodes

    def time_step(self, n: int, pull: bool = False) -> float:
        solver, steps = (self.pull if pull else self.solvers)[n], _steps(n)

        def run():
            solver.step(steps)
            self.ti.sync()

        return n * n * steps / _seconds(run) / 1e6

    def time_stream_only(self, n: int) -> float:
        kernel, steps = self.stream_only[n], _steps(n)

        def run():
            for k in range(steps):
                kernel(k % 2)
            self.ti.sync()

        return n * n * steps / _seconds(run) / 1e6

    def time_copy(self) -> dict:
        def taichi_copy():
            self.copy()
            self.ti.sync()

        def numpy_copy():
            np.copyto(self.b_np, self.a_np)

        moved = 2 * COPY_BYTES / 1e9
        return {
            "copy_gb_s": moved / _seconds(taichi_copy),
            "numpy_copy_gb_s": moved / _seconds(numpy_copy) if self.host_copy else 0.0,
        }

    def serve(self) -> None:
        print(json.dumps({"ready": True, "arch": self.info.arch}), flush=True)
        for line in sys.stdin:
            words = line.split()
            if not words or words[0] == "quit":
                return
            if words[0] == "time":
                n = int(words[1])
                reply = {"n": n, "mlups": self.time_step(n)}
                reply["pull_mlups"] = self.time_step(n, pull=True)
                reply["stream_mlups"] = self.time_stream_only(n)
            elif words[0] == "copy":
                reply = self.time_copy()
            else:
                reply = {"error": f"unknown command {words[0]!r}"}
            print(json.dumps(reply), flush=True)


class Child:
    """A worker process spoken to line by line (one JSON reply per command)."""

    def __init__(self, cmd: list[str], what: str):
        self.what = what
        self.proc = subprocess.Popen(
            cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, bufsize=1
        )
        self.hello = self._reply()

    def _reply(self) -> dict:
        while True:
            line = self.proc.stdout.readline()
            if not line:
                code = self.proc.wait()
                raise RuntimeError(f"the {self.what} worker stopped (exit code {code})")
            line = line.strip()
            if line.startswith("{"):
                return json.loads(line)

    def ask(self, command: str) -> dict:
        self.proc.stdin.write(command + "\n")
        self.proc.stdin.flush()
        reply = self._reply()
        if "error" in reply:
            raise RuntimeError(f"the {self.what} worker: {reply['error']}")
        return reply

    def close(self) -> None:
        if self.proc.poll() is None:
            self.proc.stdin.write("quit\n")
            self.proc.stdin.close()
            self.proc.wait(timeout=60)


# ---------------------------------------------------------------- the peer
def peer_python(env: Path) -> Path:
    """The peer environment's Python, creating the environment and installing lbmpy first."""
    python = env / "bin" / "python"
    probe = [str(python), "-c", "import lbmpy, pystencils"]
    if python.exists() and subprocess.run(probe, capture_output=True).returncode == 0:
        return python
    print(f"installing {', '.join(PEER_PACKAGES)} into {env} ...", file=sys.stderr, flush=True)
    subprocess.run([sys.executable, "-m", "venv", str(env)], check=True)
    subprocess.run([str(python), "-m", "pip", "install", "-q", *PEER_PACKAGES], check=True)
    return python


# ---------------------------------------------------------------- the C copy
class CCopy:
    """A C copy loop between two numpy arrays per lattice size, compiled here; ``None`` from
    :meth:`build` where no C compiler (or OpenMP) is found."""

    def __init__(self, lib, sizes: dict[str, int], threads: int):
        self.lib, self.threads = lib, threads
        self.arrays = {k: (np.ones(b, np.uint8), np.zeros(b, np.uint8)) for k, b in sizes.items()}
        for key in self.arrays:
            self.gb_s(key)  # touch every page

    @classmethod
    def build(cls, sizes: dict[str, int], threads: int):
        compiler = shutil.which("cc") or shutil.which("gcc")
        if compiler is None:
            return None
        folder = Path(tempfile.mkdtemp(prefix="tirbc-bench-"))
        source, library = folder / "copy.c", folder / "copy.so"
        source.write_text(C_COPY)
        flags = ["-O3", "-march=native", "-fopenmp", "-shared", "-fPIC"]
        built = subprocess.run(
            [compiler, *flags, str(source), "-o", str(library)], capture_output=True, text=True
        )
        if built.returncode != 0:
            print(f"no C copy bound: {built.stderr.strip()[:200]}", file=sys.stderr)
            return None
        lib = ctypes.CDLL(str(library))
        lib.copy.argtypes = [ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int]
        return cls(lib, sizes, threads)

    def gb_s(self, key: str) -> float:
        a, b = self.arrays[key]

        def run():
            self.lib.copy(a.ctypes.data, b.ctypes.data, a.nbytes, self.threads)

        return 2 * a.nbytes / _seconds(run) / 1e9


# ---------------------------------------------------------------- the parent
def numpy_mlups(n: int, repeats: int) -> float:
    from tirbc.fluid import numpy_reference as npref
    from tirbc.lattice import W

    f = np.broadcast_to(W[:, None, None], (9, n, n)).astype(np.float32).copy()

    def step():
        npref.step(f, 0.8)

    step()
    return n * n / statistics.median(_seconds(step) for _ in range(repeats)) / 1e6


def measure(precision: str, args, peer: Path | None) -> dict:
    """Interleaved repeats of tirbc (and the peer) at every size; medians."""
    sizes = [str(n) for n in args.sizes]
    cmd = [sys.executable, __file__, "--worker", precision, "--arch", args.arch, "--sizes", *sizes]
    if args.threads:
        cmd += ["--threads", str(args.threads)]
    print(f"building tirbc's {precision} solvers ...", file=sys.stderr, flush=True)
    ours = Child(cmd, f"tirbc {precision}")
    threads = args.threads or os.cpu_count() or 1
    footprint = {n: BYTES_PER_UPDATE[precision] // 2 * int(n) ** 2 for n in sizes}  # a buffer
    c_copy = CCopy.build(footprint, threads) if args.arch == "cpu" else None
    peers = {}
    try:
        for name, (streaming, simd) in PEER_KERNELS.items() if peer is not None else ():
            print(f"building lbmpy's {name} kernels ...", file=sys.stderr, flush=True)
            peers[name] = Child(
                [str(peer), str(HERE / "peer_lbmpy.py"), "--worker-loop", "--sizes", *sizes,
                 "--precision", precision, "--threads", str(threads), "--streaming", streaming,
                 "--simd", simd],
                f"lbmpy {name}",
            )  # fmt: skip
        keys = ["mlups", "pull_mlups", "stream_mlups", "c_copy_gb_s"]
        keys += [f"{k}_{s}" for s in peers for k in ("peer", "peer_kernel")]
        samples = {k: {n: [] for n in sizes} for k in keys}
        copies = []
        for r in range(args.repeats):
            print(f"{precision}: repeat {r + 1} of {args.repeats}", file=sys.stderr, flush=True)
            copies.append(ours.ask("copy"))
            for n in sizes:
                got = ours.ask(f"time {n}")
                samples["mlups"][n].append(got["mlups"])
                samples["pull_mlups"][n].append(got["pull_mlups"])
                samples["stream_mlups"][n].append(got["stream_mlups"])
                if c_copy is not None:
                    samples["c_copy_gb_s"][n].append(c_copy.gb_s(n))
                for streaming, child in peers.items():
                    got = child.ask(f"time {n}")
                    samples[f"peer_{streaming}"][n].append(got["mlups"])
                    samples[f"peer_kernel_{streaming}"][n].append(got["mlups_kernel_only"])
    finally:
        ours.close()
        for child in peers.values():
            child.close()
    median = {k: {n: statistics.median(v) for n, v in d.items() if v} for k, d in samples.items()}
    result = {
        "arch": ours.hello["arch"],
        "copy_gb_s": statistics.median(c["copy_gb_s"] for c in copies),
        "numpy_copy_gb_s": statistics.median(c["numpy_copy_gb_s"] for c in copies),
        **median,
    }
    result["peer_info"] = {s: child.hello for s, child in peers.items()}
    return result


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--sizes", type=int, nargs="+", default=[256, 1024, 2048], help="lattice edge n (n x n nodes)")  # fmt: skip
    parser.add_argument("--threads", type=int, default=None, help="CPU threads (default: all cores)")  # fmt: skip
    parser.add_argument("--repeats", type=int, default=5, help="timed repeats per measurement (median)")  # fmt: skip
    parser.add_argument("--peer", choices=["lbmpy"], help="also time this peer, interleaved")
    parser.add_argument("--peer-env", type=Path, default=Path.home() / ".cache" / "tirbc" / "peer-lbmpy", help="the peer's virtual environment (created if missing)")  # fmt: skip
    parser.add_argument("--no-f64", action="store_true", help="time f32 only")
    parser.add_argument("--arch", choices=["cpu", "cuda"], default="cpu", help="Taichi backend of tirbc's runs")  # fmt: skip
    parser.add_argument("--worker", choices=["f32", "f64"], help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if any(n < 8 for n in args.sizes):
        parser.error(f"--sizes {args.sizes}: every size must be >= 8")
    if args.threads is not None and args.threads < 1:
        parser.error(f"--threads={args.threads}: must be >= 1")
    if args.repeats < 1:
        parser.error(f"--repeats={args.repeats}: must be >= 1")

    if args.worker:
        Worker(args.worker, args.sizes, args.threads, args.arch).serve()
        return 0

    if args.peer and args.arch != "cpu":
        parser.error(f"--peer {args.peer} times lbmpy's CPU kernel: use it with --arch cpu")
    peer = peer_python(args.peer_env.expanduser()) if args.peer else None
    results = {"f32": measure("f32", args, peer)}
    if not args.no_f64:
        results["f64"] = measure("f64", args, None)
    numpy_sizes = [n for n in args.sizes if n <= 1024] or args.sizes[:1]
    print("measuring numpy ...", file=sys.stderr, flush=True)
    np_mlups = {str(n): numpy_mlups(n, max(3, args.repeats // 2)) for n in numpy_sizes}

    threads = args.threads or os.cpu_count()
    cpu = cpu_model()
    print(
        f"machine: {cpu}, {os.cpu_count()} cores, "
        f"{threads} threads, backend {results['f32']['arch']}"
    )
    summary = {
        "threads": threads,
        "machine": platform.processor() or platform.machine(),
        "cpu": cpu,
    }
    for p, r in results.items():
        per_update = BYTES_PER_UPDATE[p]
        big_copy = max(r["copy_gb_s"], r["numpy_copy_gb_s"]) * 1e3 / per_update
        print(
            f"{p}: {per_update} B per update; 512 MiB copies: Taichi {r['copy_gb_s']:.1f} GB/s, "
            f"numpy {r['numpy_copy_gb_s']:.1f} GB/s"
        )
        columns = ["tirbc", "pull", "bound", "% bound", "C copy", "stream", "512MiB"]
        columns += [c for s in r["peer_info"] for c in (f"lbmpy {s}", "ratio")]
        print(f"{'size':>8}" + "".join(f"{c:>13}" for c in columns) + "   [MLUPS]")
        summary[f"copy_gb_s_{p}"] = r["copy_gb_s"]
        summary[f"numpy_copy_gb_s_{p}"] = r["numpy_copy_gb_s"]
        for n, m in r["mlups"].items():
            stream = r["stream_mlups"][n]
            c_gb_s = r["c_copy_gb_s"].get(n)
            c_copy = c_gb_s * 1e3 / per_update if c_gb_s else 0.0
            bound = max(stream, big_copy, c_copy)
            pull = r["pull_mlups"][n]
            cells = [m, pull, bound, 100 * m / bound, c_copy, stream, big_copy]
            summary[f"mlups_{p}_{n}"] = m
            summary[f"mlups_pull_{p}_{n}"] = pull
            summary[f"bound_mlups_{p}_{n}"] = bound
            summary[f"fraction_of_bound_{p}_{n}"] = m / bound
            summary[f"stream_only_mlups_{p}_{n}"] = stream
            if c_gb_s:
                summary[f"c_copy_gb_s_{p}_{n}"] = c_gb_s
            for streaming in r["peer_info"]:
                theirs = r[f"peer_{streaming}"][n]
                cells += [theirs, m / theirs]
                tag = "" if streaming == next(iter(PEER_KERNELS)) else f"_{streaming}"
                summary[f"lbmpy{tag}_mlups_{p}_{n}"] = theirs
                summary[f"lbmpy{tag}_kernel_only_mlups_{p}_{n}"] = r[f"peer_kernel_{streaming}"][n]
                summary[f"ratio_vs_lbmpy{tag}_{p}_{n}"] = m / theirs
                summary[f"ratio_pull_vs_lbmpy{tag}_{p}_{n}"] = pull / theirs
            print(f"{n:>6}^2" + "".join(f"{c:13.2f}" if c < 10 else f"{c:13.1f}" for c in cells))
        for streaming, hello in r["peer_info"].items():
            summary[f"peer_{streaming}_{p}"] = {k: v for k, v in hello.items() if k != "ready"}
    print("numpy f32 step: " + ", ".join(f"{n}^2 {v:.1f}" for n, v in np_mlups.items()) + " MLUPS")
    for n, v in np_mlups.items():
        summary[f"mlups_numpy_{n}"] = v
    print(json.dumps(summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
