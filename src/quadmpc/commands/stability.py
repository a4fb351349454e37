"""``quadmpc stability``: the stability certificate of paper §IV as files.

Writes ``DIR/stability.json`` (machine-readable, every number), ``DIR/stability.md`` (a
human-readable report, :mod:`quadmpc.experiments.stability_report`) and PNG figures of the
terminal sets X_f and the regions of attraction X_N: ``stability_z.png`` and
``stability_yaw.png`` (the 2-D sets), ``stability_x.png`` and ``stability_y.png`` (2-D slices
of the 4-D sets, the other states fixed at 0), each with its ``.axes.json`` summary.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from quadmpc.commands._common import add_vehicle_argument, open_output, write_json
from quadmpc.errors import ConfigError

NAME = "stability"
HELP = ("stability certificate: controllability, LQR terminal sets X_f, regions of "
        "attraction X_N and the Rawlings-Mayne assumptions, computed and checked")

FIGURES = ("stability_x.png", "stability_y.png", "stability_z.png", "stability_yaw.png")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """Register the flags of ``stability``."""
    add_vehicle_argument(p, "certify its model at its recommended dt (0.02 s but on the "
                            "paper's vehicle), with the weights and box given by --config or "
                            "the defaults (Q = R = I, Table I)")
    p.add_argument("--config", help="scenario TOML: its params, dt and [controller.mpc] "
                                    "horizon / q_scale / r_scale / constraints are used")
    p.add_argument("--horizon", type=int, help="MPC horizon N (overrides the config)")
    p.add_argument("--quick", action="store_true", help="fewer samples (a few seconds)")
    p.add_argument("--seed", type=int, default=0, help="seed of all sampling (default 0)")
    p.add_argument("--exact-4d", action="store_true",
                   help="also compute the exact 4-D X_N of the x and y subsystems by vertex "
                        "enumeration (slow: about 30 s each)")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--force", action="store_true", help="overwrite existing files in --out")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG figures")
    p.add_argument("--progress", choices=["auto", "on", "off"], default="auto",
                   help="progress bar per subsystem and stage on stderr (auto: only on a "
                        "terminal)")


@contextlib.contextmanager
def _stage_bar(mode: str) -> Iterator[Callable[[str, str], None] | None]:
    """A ``stage(subsystem, name)`` callback advancing a tqdm bar (one step per subsystem
    and stage), or ``None`` when progress is off."""
    on = mode == "on" or (mode == "auto" and sys.stderr.isatty())
    if not on:
        yield None
        return
    from tqdm import tqdm

    from quadmpc.analysis.stability import STAGES
    from quadmpc.linear.hover import SUBSYSTEM_NAMES

    bar = tqdm(total=len(SUBSYSTEM_NAMES) * len(STAGES), desc="stability", unit="stage",
               file=sys.stderr, leave=False, mininterval=0)
    seen = [0]

    def stage(sub: str, name: str) -> None:
        if seen[0]:
            bar.update(1)
        seen[0] += 1
        bar.set_description(f"stability {sub}: {name}")

    try:
        yield stage
    finally:
        bar.update(bar.total - bar.n)
        bar.close()


def settings_from_config(path: str | None) -> dict[str, Any]:
    """``params``, ``dt``, ``horizon``, ``q_scale``, ``r_scale``, ``constraints`` of a scenario.

    Defaults (no file): design defaults (Ts = 0.05 s, N = 20, Q = I, R = I, Table I). The
    ``[controller.mpc]`` table is read by the same :class:`~quadmpc.config.MPCSettings` as
    ``quadmpc run`` (same keys, bounds and errors); the certificate covers the ``"table1"``
    and ``"rotor"`` limits (``"auto"`` is Table I on the paper's vehicle).
    """
    from quadmpc.analysis.stability import CONSTRAINT_CHOICES
    from quadmpc.config import MPCSettings
    from quadmpc.defaults import DT, HORIZON
    from quadmpc.vehicles.params import QuadrotorParams

    out: dict[str, Any] = {"params": QuadrotorParams(), "dt": DT, "horizon": HORIZON,
                           "q_scale": 1.0, "r_scale": 1.0, "constraints": "table1"}
    if path is None:
        return out
    from quadmpc.experiments.scenario import load_scenario
    from quadmpc.vehicles.presets import is_paper_vehicle

    sc = load_scenario(Path(path))
    out["params"], out["dt"] = sc.params, sc.dt
    ctrl = sc.raw.get("controller", {})
    table = ctrl.get("mpc") if isinstance(ctrl, dict) else None
    st = MPCSettings.from_dict(table, "controller.mpc")
    constraints = st.constraints
    if constraints == "auto" and is_paper_vehicle(sc.params):
        constraints = "table1"
    if constraints not in CONSTRAINT_CHOICES:
        raise ConfigError(f"controller.mpc.constraints = {constraints!r}: the stability "
                          f"certificate covers {list(CONSTRAINT_CHOICES)}")
    out.update(horizon=st.horizon, q_scale=st.q_scale, r_scale=st.r_scale,
               constraints=constraints)
    return out


def run(args: argparse.Namespace) -> int:
    """Execute ``quadmpc stability``."""
    from quadmpc.analysis.stability import SubsystemCertificate, certify
    from quadmpc.defaults import check_horizon
    from quadmpc.experiments.stability_report import markdown_report, plot_certificate

    if args.horizon is not None:
        try:
            check_horizon(args.horizon, "--horizon")
        except (TypeError, ValueError) as exc:
            raise ConfigError(str(exc)) from exc
    st = settings_from_config(args.config)
    if getattr(args, "vehicle", None) is not None:  # the preset's model and sample time
        from quadmpc.config import vehicle_preset
        from quadmpc.vehicles.presets import recommended_dt

        st["params"] = vehicle_preset(args.vehicle, "--vehicle")
        st["dt"] = recommended_dt(st["params"])
    if args.horizon is not None:
        st["horizon"] = args.horizon
    with open_output(args, NAME) as out:
        names = ["stability.json", "stability.md"] + ([] if args.no_plot else [
            *FIGURES, *(f.replace(".png", ".axes.json") for f in FIGURES)])
        targets = out.files(*names)
        t0 = time.perf_counter()
        print(f"stability: N={st['horizon']}, dt={st['dt']} s, Q={st['q_scale']}·I, "
              f"R={st['r_scale']}·I, constraints={st['constraints']}"
              f"{' (quick)' if args.quick else ''}", flush=True)
        with _stage_bar(getattr(args, "progress", "auto")) as stage:
            res = certify(st["params"], st["dt"], st["horizon"], st["q_scale"], st["r_scale"],
                          st["constraints"], quick=args.quick, seed=args.seed, keep_sets=True,
                          progress=lambda m: print("  " + m, flush=True),
                          exact_4d=args.exact_4d, stage=stage)
        certs: dict[str, SubsystemCertificate] = res.pop("_certificates")
        res["settings"]["config"] = args.config
        write_json(targets["stability.json"], res)
        out.write_text("stability.md", markdown_report(res))
        if not args.no_plot:
            for name, cert in certs.items():
                plot_certificate(cert, targets[f"stability_{name}.png"], res["settings"])
    verdict = "every check passed" if res["all_passed"] else "SOME CHECKS FAILED"
    print(f"stability: {verdict} in {time.perf_counter() - t0:.1f} s -> {out.root}")
    return 0 if res["all_passed"] else 1
