"""The automatic choices against every alternative, on scenes they were not tuned on.

    .venv/bin/python benchmarks/advice.py             # nine scenes at 320x180, budgets 16 and 64 spp
    .venv/bin/python benchmarks/advice.py --quick     # two scenes at 96x54, one budget
    options: --out PATH

Each scene of ``advice_scenes.SCENES`` (diffuse, glossy, metallic, glass, texture, emitting materials,
lamps as objects and as meshes, a volume in a room, fine geometry, a smooth volume) is rendered with 25%
of its pixels at a budget of ``s`` samples per rendered pixel, every way ``cvr render`` offers:

- the defaults, as ``cvr render`` runs them (every ``auto``);
- the samples as rendered (LPS), recovered by each method, with an adaptive share of 0.2 and 0.4, and with
  twice the samples (the adaptive pass's time);
- the lattice denoised at its resolution, recovered by each method; with the albedo guide on, off and
  ``auto`` (decided from the frame);
- and, for the advice's margin, the full frame at ``s/4`` samples (the same samples per frame) denoised by
  Cycles.

Seconds: the whole render and recovery of each, in one process, the least of two runs of the case. For each
``auto`` (denoise, guides, method) a second table sets its choice against the alternatives of that one
setting, the others at their defaults: the gap to the best in display PSNR, and the time against the fastest
alternative at least as good (a pass: within 0.3 dB of the best, and no more than 10% slower for no gain). The
albedo guide's decision from the frame is also set against a rule from the materials (off where a visible
material is glossy, metallic, glass or emits); the adaptive pass, which only the samples as rendered take, is
set against the one-pass render of twice the samples (equal time).

Writes docs/benchmarks/advice.md and, for the advice the tool prints, operators/measured_advice.json
(with ``--quick``: bench_out/advice.md only; ``--out`` a file or folder). Per-case results are kept in
bench_out/advice/ so an interrupted full run goes on where it stopped (delete it to measure again).
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))

import bpy  # noqa: E402

from cvr import operators, solvers  # noqa: E402
from cvr.operators import advice  # noqa: E402
import advice_scenes  # noqa: E402
import cycles_renders  # noqa: E402
import report  # noqa: E402
from equal_time import quick_run  # noqa: E402

#: ``repeats``: each case is measured that many times and each option keeps its least time (the machine's
#: other work slows single runs by tens of percent)
FULL = dict(width=320, height=180, budgets=(16, 64), scenes=list(advice_scenes.SCENES), repeats=2)
QUICK = dict(width=96, height=54, budgets=(16,), scenes=["glossy", "diffuse texture"], repeats=1)
FRACTION = 0.25
METHODS = ("ss", "triharmonic", "hybrid", "tv")
ADAPTIVE_SHARES = (0.2, 0.4)
#: a pass: within this many dB of the best alternative ...
WITHIN_DB = 0.3
#: ... and no more than this much slower than an alternative at least as good
SLOWER = 1.10


def material_rule(scene) -> bool:
    """The alternative to the guide's decision from the frame: on unless a material of an object the render
    sees is glossy (roughness below 0.25), metallic, glass or emits."""
    for obj in scene.objects:
        if obj.hide_render or obj.type != "MESH":
            continue
        for slot in obj.material_slots:
            tree = slot.material.node_tree if slot.material else None
            for node in tree.nodes if tree else ():
                if node.bl_idname in ("ShaderNodeBsdfGlossy", "ShaderNodeBsdfAnisotropic", "ShaderNodeBsdfGlass",
                                      "ShaderNodeBsdfRefraction", "ShaderNodeEmission"):
                    return False
                if node.bl_idname == "ShaderNodeBsdfPrincipled":
                    value = {name: node.inputs[name].default_value for name in
                             ("Roughness", "Metallic", "Transmission Weight", "Emission Strength")}
                    if (value["Roughness"] < 0.25 or value["Metallic"] > 0.5 or value["Transmission Weight"] > 0.5
                            or value["Emission Strength"] > 0):
                        return False
    return True


def measure(scene, ref, budget: int, log) -> dict:
    """``{option: {"display": dB, "linear": dB, "seconds": s, ...}}`` of every way to render ``scene``."""
    results = {}

    def keep(option, image, seconds, **extra):
        results[option] = dict(display=solvers.display_psnr(ref, image),
                               linear=solvers.psnr(ref, image, data_range=float(ref.max())), seconds=seconds, **extra)
        log(f"  {option}: {results[option]['display']:.2f} dB, {seconds:.1f} s {extra or ''}")

    def compressive(**options):
        frame = operators.render_compressive(scene, fraction=FRACTION, samples=budget, **options)
        seconds = frame.render_seconds + frame.recovery_seconds
        return frame, solvers.combined_rgb(frame.recovered, frame.channels), seconds

    operators.render_sparse(scene, FRACTION, samples=1)  # the process's first render of a scene loads and syncs it
    denoise, denoise_why = advice.choose_denoise(scene, "auto", fraction=FRACTION, samples=budget)
    guides, guides_why = advice.choose_guides(scene, "auto", denoise=denoise)
    adaptive = advice.ADAPTIVE_SHARE if not denoise else 0.0
    frame, image, seconds = compressive(distribution="grid" if denoise else "lps", denoise=denoise, guides=guides,
                                        adaptive=adaptive)
    keep("defaults", image, seconds, denoise=denoise, denoise_why=denoise_why, guides=str(guides),
         guides_why=guides_why, adaptive=adaptive, notes=frame.sparse.notes)

    for denoised in (False, True):
        route = "lattice, denoised" if denoised else "LPS as rendered"
        sparse = operators.render_sparse(scene, FRACTION, distribution="grid" if denoised else "lps",
                                         samples=budget, denoise=denoised)
        for method in ("auto",) + METHODS:
            chosen = []
            start = time.perf_counter()
            recovered = solvers.recover_sparse(sparse, method, report=lambda text: chosen.append(text.split()[1])
                                               if text.startswith("auto: ") else None)
            image = solvers.combined_rgb(recovered, sparse.channels)
            keep(f"{route}, {method}", image, sparse.seconds + time.perf_counter() - start,
                 chosen=chosen[0] if chosen else method)
    for share in ADAPTIVE_SHARES:
        _, image, seconds = compressive(distribution="lps", adaptive=share)
        keep(f"LPS as rendered, auto, adaptive {share:g}", image, seconds)
    frame = operators.render_compressive(scene, fraction=FRACTION, samples=2 * budget, distribution="lps")
    keep("LPS as rendered, auto, 2x samples", solvers.combined_rgb(frame.recovered, frame.channels),
         frame.render_seconds + frame.recovery_seconds)
    if not advice.is_volume_scene(scene):
        for guide in (True, "auto"):
            frame, image, seconds = compressive(distribution="grid", denoise=True, guides=guide)
            keep(f"lattice, denoised, auto, guide {'on' if guide is True else 'auto'}", image, seconds,
                 notes=frame.sparse.notes)
        results["material rule"] = material_rule(scene)
    scene.cycles.use_denoising = True
    full = operators.render_sparse(scene, 1.0, backend="mask", samples=max(1, budget // 4))
    scene.cycles.use_denoising = False
    keep("full frame + OIDN", solvers.combined_rgb(full.pixels, full.channels), full.seconds)
    return results


def judge(auto: str, alternatives: list[str], results: dict) -> dict:
    """``auto``'s row against ``alternatives``: the gap to the best and the time against the fastest at least
    as good, and whether that passes."""
    best = max(alternatives, key=lambda name: results[name]["display"])
    gap = results[best]["display"] - results[auto]["display"]
    as_good = [name for name in alternatives if results[name]["display"] >= results[auto]["display"] - 0.05]
    fastest = min(as_good, key=lambda name: results[name]["seconds"]) if as_good else auto
    ratio = results[auto]["seconds"] / results[fastest]["seconds"]
    return dict(best=best, gap=gap, fastest=fastest, ratio=ratio, ok=gap <= WITHIN_DB and ratio <= SLOWER)


def dimensions(results: dict) -> dict:
    """``{setting: (auto's row, alternatives' rows)}`` for each automatic choice of this case."""
    defaults = results["defaults"]
    route = "lattice, denoised" if defaults["denoise"] else "LPS as rendered"
    out = {"method": (f"{route}, auto", [f"{route}, {m}" for m in METHODS])}
    lattice_route = ("lattice, denoised, auto, guide auto" if "lattice, denoised, auto, guide auto" in results
                     else "lattice, denoised, auto")
    out["denoise"] = ("defaults", ["LPS as rendered, auto", lattice_route])
    if "material rule" in results:
        out["guides"] = ("lattice, denoised, auto, guide auto", ["lattice, denoised, auto",
                                                                 "lattice, denoised, auto, guide on"])
    return out


def adaptive_at_equal_time(results: dict) -> dict:
    """Each adaptive share against the one-pass render of twice the samples (about the same time): wins where it
    is better and no more than 10% slower."""
    twice = results["LPS as rendered, auto, 2x samples"]
    out = {}
    for share in ADAPTIVE_SHARES:
        row = results[f"LPS as rendered, auto, adaptive {share:g}"]
        out[share] = dict(gain=row["display"] - twice["display"], ratio=row["seconds"] / twice["seconds"],
                          wins=row["display"] > twice["display"] and row["seconds"] <= SLOWER * twice["seconds"])
    return out


def markdown(cases: dict, width: int, height: int) -> tuple[str, dict]:
    lines = [f"Every scene at {width}x{height}, 25% of the pixels; budget: samples per rendered pixel. Display "
             "PSNR (clipped, gamma 2.2) and linear PSNR in dB against each scene's converged reference (no "
             "denoising); seconds of the whole render and recovery, and their ratio to the defaults' of the same "
             "case.", "", "## Every option", "",
             "| scene | budget | option | display PSNR | PSNR | seconds | time / defaults |",
             "|---|---|---|---|---|---|---|"]
    for (name, budget), results in cases.items():
        base = results["defaults"]["seconds"]
        for option, row in results.items():
            if option == "material rule":
                continue
            label = option
            if option == "defaults":
                guide = row["guides"]
                if guide == "auto":
                    guide = "auto: " + ("on" if any(n.startswith("albedo guide on") for n in row["notes"]) else "off")
                label = (f"defaults (denoise {'on' if row['denoise'] else 'off'}, guide {guide}, adaptive "
                         f"{row['adaptive']:g})")
            elif row.get("chosen") and option.endswith(", auto"):
                label += f" (chose {row['chosen']})"
            lines.append(f"| {name} | {budget} | {label} | {row['display']:.2f} | {row['linear']:.2f} | "
                         f"{row['seconds']:.1f} | {row['seconds'] / base:.2f} |")
    lines += ["", "## Each automatic choice against its alternatives", "",
              "The other settings at their defaults; best: the alternative with the highest display PSNR; gap: its "
              "lead over auto (dB); time: auto's seconds over those of the fastest alternative at least as good "
              f"(within 0.05 dB). A pass: gap at most {WITHIN_DB} dB and time at most {SLOWER:.2f}.", "",
              "| scene | budget | setting | auto | best | gap (dB) | fastest as good | time | pass |",
              "|---|---|---|---|---|---|---|---|---|"]
    worst = {}
    for (name, budget), results in cases.items():
        for setting, (auto, alternatives) in dimensions(results).items():
            verdict = judge(auto, alternatives, results)
            worst[setting] = max(worst.get(setting, -99.0), verdict["gap"])
            lines.append(f"| {name} | {budget} | {setting} | {auto} | {verdict['best']} | {verdict['gap']:.2f} | "
                         f"{verdict['fastest']} | {verdict['ratio']:.2f} | {'yes' if verdict['ok'] else '**no**'} |")
    lines += ["", "Worst gap of each automatic choice over the set: "
              + ", ".join(f"{setting} {gap:.2f} dB" for setting, gap in worst.items()) + ".", ""]
    lines += ["## The albedo guide: decided from the frame or from the materials", "",
              "Right: the decision picks the better of guide on and off (or one within 0.3 dB of it).", "",
              "| scene | budget | guide off | guide on | from the frame | right | from the materials | right |",
              "|---|---|---|---|---|---|---|---|"]
    right = {"frame": 0, "materials": 0, "cases": 0}
    for (name, budget), results in cases.items():
        if "material rule" not in results:
            continue
        off, on = (results["lattice, denoised, auto"]["display"],
                   results["lattice, denoised, auto, guide on"]["display"])
        notes = results["lattice, denoised, auto, guide auto"]["notes"]
        frame_on = any(note.startswith("albedo guide on") for note in notes)
        rule_on = results["material rule"]

        def is_right(choice):
            return (on if choice else off) >= max(on, off) - WITHIN_DB

        right["frame"] += is_right(frame_on)
        right["materials"] += is_right(rule_on)
        right["cases"] += 1
        lines.append(f"| {name} | {budget} | {off:.2f} | {on:.2f} | {'on' if frame_on else 'off'} | "
                     f"{'yes' if is_right(frame_on) else 'no'} | {'on' if rule_on else 'off'} | "
                     f"{'yes' if is_right(rule_on) else 'no'} |")
    lines += ["", f"Right in {right['frame']} of {right['cases']} cases from the frame, {right['materials']} of "
              f"{right['cases']} from the materials.", ""]
    lines += ["## The adaptive pass at equal time", "",
              "The adaptive pass adds pixels off the lattice, so it runs on the samples as rendered (LPS, method "
              "auto). Each share against the one-pass render at twice the samples, which takes about as long; it "
              "wins where it is better and no more than 10% slower. The defaults' frame beside them.", "",
              "| scene | budget | one pass | twice the samples | " + " | ".join(
                  f"adaptive {share:g}" for share in ADAPTIVE_SHARES) + " | defaults | adaptive wins |",
              "|---|---|---|---|" + "---|" * len(ADAPTIVE_SHARES) + "---|---|"]
    wins = 0
    for (name, budget), results in cases.items():
        verdicts = adaptive_at_equal_time(results)
        cells = [f"{results[k]['display']:.2f} ({results[k]['seconds']:.1f} s)" for k in
                 ["LPS as rendered, auto", "LPS as rendered, auto, 2x samples"]
                 + [f"LPS as rendered, auto, adaptive {share:g}" for share in ADAPTIVE_SHARES]]
        won = [f"{share:g}" for share, verdict in verdicts.items() if verdict["wins"]]
        wins += bool(won)
        lines.append(f"| {name} | {budget} | " + " | ".join(cells) + f" | {results['defaults']['display']:.2f} | "
                     f"{', '.join(won) or 'no'} |")
    lines += ["", f"An adaptive share wins at equal time in {wins} of {len(cases)} cases.", ""]
    margins = {"surfaces": [], "volumes": [], "lattice": []}
    lines += ["## A full render with fewer samples and the denoiser", "",
              "The full frame at a quarter of the budget (the same samples per frame) denoised by Cycles, against "
              "the defaults.", "", "| scene | budget | full + OIDN | defaults | lead (dB) | time / defaults |",
              "|---|---|---|---|---|---|"]
    for (name, budget), results in cases.items():
        full, ours = results["full frame + OIDN"], results["defaults"]
        lead = full["display"] - ours["display"]
        margins["surfaces" if "material rule" in results else "volumes"].append(lead)
        if "material rule" in results:
            margins["lattice"].append(ours["display"] - results["LPS as rendered, auto"]["display"])
        lines.append(f"| {name} | {budget} | {full['display']:.2f} | {ours['display']:.2f} | {lead:.2f} | "
                     f"{full['seconds'] / ours['seconds']:.2f} |")
    return "\n".join(lines), margins


def main(argv=None):
    args, cache = quick_run(__doc__, "advice", argv)
    run = report.Report(__file__, "The automatic choices against every alternative",
                        "Display PSNR and seconds of the defaults of cvr render (denoise, albedo guide, method: "
                        "auto; no adaptive pass) against every alternative, on nine scenes of different kinds at two "
                        "budgets.", argv)
    settings = QUICK if args.quick else FULL
    width, height = settings["width"], settings["height"]
    kept = cache.parent / "advice"
    kept.mkdir(parents=True, exist_ok=True)
    cases = {}
    for name in settings["scenes"]:
        build, reference_samples = advice_scenes.SCENES[name]
        ref = cycles_renders.cached_render(name, build, width, height, reference_samples // (8 if args.quick else 1),
                                           cache=cache)
        for budget in settings["budgets"]:
            path = kept / f"{name.replace(' ', '_')}-{width}x{height}-{budget}-{bpy.app.version_string}.json"
            if path.exists() and not args.quick:
                cases[name, budget] = json.loads(path.read_text())
                continue
            print(f"{name}, {budget} samples per rendered pixel", flush=True)
            scene = build(width, height, budget)
            for layer in scene.view_layers:  # as a user's scene (paper_scenes stores them for paper.py)
                layer.cycles.denoising_store_passes = False
            runs = [measure(scene, ref, budget, print) for _ in range(settings["repeats"])]
            for option, row in runs[0].items():  # the same frames each time; the least of the times
                if isinstance(row, dict):
                    row["seconds"] = min(run[option]["seconds"] for run in runs)
            cases[name, budget] = runs[0]
            if not args.quick:
                path.write_text(json.dumps(cases[name, budget]))
    text, margins = markdown(cases, width, height)
    print(text)
    run.write(report.output_path(args.out, args.quick, "advice"), text)
    if not args.quick and args.out is None:
        advice.record({key: [round(min(values), 1), round(max(values), 1)] for key, values in (
            (advice.LATTICE_LEAD, margins["lattice"]), (advice.FULL_RENDER_LEAD, margins["surfaces"]))})


if __name__ == "__main__":
    main()
