"""What the profilers and GPU benchmarks share: a launch timer, the time of a captured launch, the case arguments
and one builder of the benchmark cases (S, T, T_narrow, the paper-sized sweep)."""

from __future__ import annotations

import time
from collections import defaultdict

import warp as wp

from .case_s import build_case_s
from .case_t import build_case_t

__all__ = ["LaunchTimer", "PAIRS_ONCE", "add_case_arguments", "build_case", "seconds_per_launch"]


def seconds_per_launch(launch, device, repeats: int = 200) -> float:
    """Seconds per ``launch()`` (a function that only launches): on CUDA captured ``repeats`` times in one graph and
    the graph replayed 5 times (inputs stay in L2, as between the kernels of a step), on the CPU looped; one call
    before either (module loads)."""
    launch()
    wp.synchronize_device(device)
    if wp.get_device(device).is_cuda:
        with wp.ScopedCapture(device=device) as capture:
            for _ in range(repeats):
                launch()
        wp.capture_launch(capture.graph)
        wp.synchronize_device(device)
        t0 = time.perf_counter()
        for _ in range(5):
            wp.capture_launch(capture.graph)
        wp.synchronize_device(device)
        return (time.perf_counter() - t0) / (5 * repeats)
    t0 = time.perf_counter()
    for _ in range(repeats):
        launch()
    return (time.perf_counter() - t0) / repeats


class LaunchTimer:
    """Replaces wp.launch and wp.copy by timed versions while active."""

    def __init__(self, device):
        self.device = device
        self.total = defaultdict(float)
        self.calls = defaultdict(int)
        self._launch, self._copy = wp.launch, wp.copy

    def __enter__(self):
        timer = self

        def launch(kernel, *args, **kwargs):
            wp.synchronize_device(timer.device)
            t0 = time.perf_counter()
            out = timer._launch(kernel, *args, **kwargs)
            wp.synchronize_device(timer.device)
            timer.add(kernel.key, time.perf_counter() - t0)
            return out

        def copy(*args, **kwargs):
            wp.synchronize_device(timer.device)
            t0 = time.perf_counter()
            out = timer._copy(*args, **kwargs)
            wp.synchronize_device(timer.device)
            timer.add("wp.copy", time.perf_counter() - t0)
            return out

        wp.launch, wp.copy = launch, copy
        return self

    def __exit__(self, *exc):
        wp.launch, wp.copy = self._launch, self._copy

    def add(self, name, seconds):
        self.total[name] += seconds
        self.calls[name] += 1


PAIRS_ONCE = {"auto": None, "on": True, "off": False}


def add_case_arguments(parser, *, case: str, n: int) -> None:
    """``--case``, ``--n`` (case S) and ``--pairs-once auto|on|off`` (-> ``args.pairs_once`` None / True / False),
    the arguments of :func:`build_case`."""
    parser.add_argument("--case", default=case, choices=["T", "T_narrow", "S", "sweep", "batch"],
                        help="sweep: the paper-sized sweep run (tools/run_sweep_paper.py; its bed settles first); "
                             "batch: --worlds copies of T_narrow, one ToolGroup (tools/bench_batch.py)")
    parser.add_argument("--worlds", type=int, default=16, help="case batch: worlds")
    parser.add_argument("--contact-path", default=None, choices=["slot", "particle"],
                        help="Simulation(contact_path=...) (default: the automatic choice)")
    parser.add_argument("--skin", type=float, default=None,
                        help="Simulation(skin=...) [m] (default: warpdem.engine.simulation.default_skin)")
    parser.add_argument("--n", type=int, default=n, help="case S: particles")
    parser.add_argument("--pairs-once", type=lambda v: PAIRS_ONCE[v], default=None, metavar="{auto,on,off}",
                        help="auto (default), on or off: Simulation(pairs_once=...)")
    parser.add_argument("--reorder-every", type=int, default=None,
                        help="Simulation(reorder_every=...): steps between spatial reorders (default: the device's)")
    parser.add_argument("--shuffle", type=int, default=None, help="case T: list the particles in a random order (seed)")


def build_case(case: str, n: int, device, pairs_once: bool | None = None, reorder_every: int | None = None,
               shuffle: int | None = None, worlds: int = 16, **simulation_options):
    """The simulation of case S (``n`` particles, poly radii), T or T_narrow (the peers' state, listed in a
    random order with ``shuffle``; ``n`` unused), the paper-sized sweep or the batched T_narrow case (``worlds``
    copies, one ToolGroup); ``simulation_options``: more keyword arguments of Simulation (e.g.
    contact_path)."""
    if case == "batch":
        from .batch_t import build_batch_t

        sim, _ = build_batch_t(worlds, device, group=True, contact_path=simulation_options.get("contact_path"),
                               skin=simulation_options.get("skin"))
        return sim
    if case == "S":
        return build_case_s(n, "poly", device, pairs_once=pairs_once, reorder_every=reorder_every,
                            **simulation_options)
    if case == "sweep":
        from ..scene.build import build_simulation, make_bed
        from .sweep_paper import paper_scene

        scene = paper_scene()
        sim, _, _ = build_simulation(scene, make_bed(scene, device=device), device=device, pairs_once=pairs_once,
                                     reorder_every=reorder_every, **simulation_options)
        return sim
    sim, _, _ = build_case_t(case, device, pairs_once=pairs_once, reorder_every=reorder_every, shuffle=shuffle,
                             **simulation_options)
    return sim
