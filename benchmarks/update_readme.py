"""Render benchmarks/results/*.json into the README's "Measured figures" and benchmarks/RESULTS.md.

    .venv/bin/python benchmarks/update_readme.py

Replaces the text between <!-- figures --> and <!-- /figures --> in README.md with the headline
figures (throughput, the task suite's summary, the classifier, the stage-1 headline table and its
curves), and writes every other table (all stage-1 runs and their commands, the probes, the task
suite per task) to benchmarks/RESULTS.md. Why two files: the README is a user's entry point, and
the full record runs to several hundred lines.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from compare_rows import paired_comparison, summary_text

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"


def load(name: str) -> dict | None:
    p = RESULTS / name
    if not p.exists():
        return None
    data = json.loads(p.read_text())
    return seed_ordered(data) if name == "single_task.json" else data


def seed_ordered(results: dict) -> dict:
    """Each stage-1 row's per-seed figures in seed order. Why: two benches running seeds of one row
    side by side store them in the order they finished, and the tables list seeds (and take seed 0's
    curve) by position."""
    for rows in results.values():
        for e in rows.values():
            for k, v in e.items():
                if isinstance(v, dict) and v and all(str(x).isdigit() for x in v):
                    e[k] = dict(sorted(v.items(), key=lambda kv: int(kv[0])))
    return results


def fmt(v, digits=2) -> str:
    return "-" if v is None else (f"{v:.{digits}f}" if isinstance(v, float) else str(v))


def env_section(env: dict) -> list[str]:
    ref = env["reference_style"]
    lines = [f"### Environment throughput (`{env['command']}`)", "",
             f"Reference-style episode (full-mesh Panda, 300-step reset, 49 steps, 50 TinyRenderer frames): "
             f"{ref['s_per_episode']:.2f} s ({ref['episodes_per_s']:.2f} episodes/s; reset {ref['breakdown_s']['reset']:.2f} s, "
             f"frames {ref['breakdown_s']['render']:.2f} s, steps {ref['breakdown_s']['steps']:.2f} s).", "",
             "| workers | frames / episode | robot look | episodes/s | speed-up vs reference | ms physics / control / render / rest per episode |",
             "|---|---|---|---|---|---|"]
    for r in env["runs"].values():
        b = r["breakdown_ms"]
        lines.append(f"| {r['workers']} | {r['frames_per_episode']} | {r.get('robot_look', 'robot')} | {r['episodes_per_s']:.2f} | "
                     f"{r['speedup_vs_reference']:.1f}x | {b['physics']:.0f} / {b['control']:.0f} / {b['render']:.0f} / {b['other']:.0f} |")
    lines += ["", f"Two workers vs one (50 frames): {env['two_worker_scaling_50_frames']:.2f}x.", ""]
    for t in env["tracking"]:
        lines.append(f"- Tracking a 10 cm circle in 3 s ({t['controller']}): mean {t['mean_mm']:.2f} mm, "
                     f"max {t['max_mm']:.2f} mm, {t['us_per_physics_step']:.0f} µs per physics step.")
    return lines + [""]


def learner_speed_section(f: dict) -> list[str]:
    """learner_speed.json: ms per DDPG+CEM update and per acting call, by code version."""
    commands = sorted({r["command"] for r in f.values()})
    lines = ["### Learner throughput (`benchmarks/results/learner_speed.json`)", "",
             "Milliseconds per learner update (one critic step, and an actor step every "
             f"{next(iter(f.values()))['actor_update_every']}nd) on a replay batch of random 120x160 images, and per "
             "acting call with CEM for a rollout batch, on this machine's CPU (a shared 2-core VM: repeated runs "
             "of one version differ by up to 30 %, so versions are compared on runs interleaved in one sitting). "
             "Code: the commit measured. Commands:", ""]
    lines += [f"    {c}" for c in commands] + [""]
    lines += ["| key | code | vision | action | threads | batch | ms per update | updates/s | act + CEM ms (batch) |",
              "|---|---|---|---|---|---|---|---|---|"]
    for key, r in f.items():
        lines.append(f"| {key} | {r.get('code', '-')} | {r['vision']} | {'goal only' if r['goal_only'] else '350-d'} | "
                     f"{r['threads']} | {r['batch_size']} | {r['update_ms']:.0f} | {r['updates_per_s']:.2f} | "
                     f"{r['act_with_cem_ms']:.0f} ({r['rollout_batch']}) |")
    return lines + [""]


def tasks_summary(check: dict) -> list[str]:
    """Header and one-line summary of the task suite's check (the README; the table is in RESULTS.md)."""
    rows = check["tasks"]
    ok = sum(r["oracle_success"] >= 0.9 for r in rows)
    rnd = sum(r["random_success"] <= 0.1 for r in rows)
    part = [r for r in rows if r["partner_success"] is not None]
    return [f"### Task suite (`{check['command']}`, {check['seconds'] / 60:.0f} min with {check['workers']} workers)", "",
            f"{len(rows)} tasks, {rows[0]['episodes']} resets each: oracle >= 90 % on {ok}, random <= 10 % on {rnd}, "
            f"mirror partner <= 5 % on {sum(r['partner_success'] <= 0.05 for r in part)} of {len(part)}."]


def tasks_summary_section(check: dict) -> list[str]:
    return tasks_summary(check) + ["Per task: [benchmarks/RESULTS.md](benchmarks/RESULTS.md#task-suite).", ""]


def tasks_section(check: dict) -> list[str]:
    rows = check["tasks"]
    lines = tasks_summary(check) + ["", "| id | template | oracle | random | partner |", "|---|---|---|---|---|"]
    for r in rows:
        part_s = "-" if r["partner_success"] is None else f"{r['partner_success']:.2f} ({r['partner']})"
        note = " *" if r.get("random_note") else ""
        lines.append(f"| {r['task']} | {r['template']} | {r['oracle_success']:.2f} | {r['random_success']:.2f}{note} | {part_s} |")
    lines += ["", "`*`: the spec states why random success is intrinsically higher."]
    merged = sorted({r["command"] for r in rows if r.get("command")})
    for command in merged:  # rows measured later with `c2r tasks check --task ... --merge`
        ids = [r["task"] for r in rows if r.get("command") == command]
        lines.append(f"Rows {', '.join(map(str, ids))}: `{command}`.")
    return lines + [""]


def classifier_section(c: dict) -> list[str]:
    lines = [f"### Video classifier and reward (`{c['command']}`)", "",
             f"Data: `{c.get('data_command', '-')}`; classifier: `{c.get('train_command', '-')}`.", "",
             f"- Held-out demonstrations (unseen seeds and appearances): top-1 {c['heldout_top1']:.3f}, "
             f"top-5 {c['heldout_top5']:.3f} over {c['heldout_clips']} clips.",
             f"- Cross-embodiment (robot oracle videos, classifier trained on hand videos only): top-1 {c['robot_top1']:.2f}.",
             f"- Reward fidelity (ROC AUC of the video reward, successful vs failed robot episodes): mean "
             f"{fmt(c['fidelity_auc_mean'])}; below 0.8: {c['fidelity_auc_below_0.8'] or 'none'}.", ""]
    cost = c.get("cost", {})
    if cost:
        lines.append("- Cost: " + ", ".join(f"{k.replace('_', ' ')} {fmt(v, 1)}" for k, v in cost.items()) + ".")
        lines.append("")
    lines += ["| task | robot top-1 | held-out top-1 | reward AUC | demo yield |", "|---|---|---|---|---|"]
    for t, v in c["per_task"].items():
        lines.append(f"| {t} | {fmt(v['robot_top1'])} | {fmt(v['heldout_top1'])} | {fmt(v['fidelity_auc'])} | {fmt(v['demo_yield'])} |")
    return lines + [""]


def yield_section(y: dict) -> list[str]:
    rows = sorted(y["tasks"].items(), key=lambda kv: int(kv[0]))
    cells = ", ".join(f"{t}: {v['yield']:.1f}" for t, v in rows)
    workers, attempts = y.get("workers", 2), y.get("attempts", 10)
    mean = sum(v["yield"] for _, v in rows) / len(rows)
    low, below = y["yield_below_0.5"], y.get("yield_below_0.7")
    text = (f"{y['attempts_per_s']:.1f} attempts/s on {workers} worker{'s' if workers > 1 else ''}. Yield (kept / "
            f"attempted, {attempts} attempts per task) over {len(rows)} tasks: mean {mean:.2f}, below 0.5 on "
            f"{low or 'none'}")
    text += f", below 0.7 on {below or 'none'}." if below is not None else "."
    return [f"### Demonstration yield over the suite (`{y['command']}`)", "", text + " All: " + cells + ".", ""]


PAPER_SINGLE_TASK = {"40": 0.91, "42": 0.78, "86": 0.88, "87": 0.96, "93": 0.96, "94": 0.94, "104": 0.51, "105": 0.02}


def per_seed_text(per_seed: dict) -> str:
    """' (a, b)' for the seeds' figures when there are several, else ''."""
    return " (" + ", ".join(fmt(v) for v in per_seed.values()) + ")" if len(per_seed) > 1 else ""


def wall_mark(e: dict) -> str:
    """"†" when some seed's CPU time is its wall clock x 2 cores (runs before processor time was kept)."""
    measures = e.get("cpu_measure_per_seed", {})
    return "†" if any(measures.get(seed, "wall_x2") == "wall_x2" for seed in e["per_seed"]) else ""


HEADLINE_KINDS = ("video", "goal_only", "success")  # rows keyed by the kind alone: c2r train single's defaults
# The video reward under earlier defaults, shown beside today's so that each change stays visible
# (docs/stage1-findings.md): sessions 37-48 (action cost 0.2, no workspace cost; session 49) and 26-36 (the
# front camera's classifier alone, the full force noise; session 37)
EARLIER_VIDEO_ROWS = ("video_acost20", "video_front")
HEADLINE_COLUMNS = HEADLINE_KINDS + EARLIER_VIDEO_ROWS
# suffixes of the rows that ran earlier defaults, newest first: sessions 37-48 (action cost 0.2, no
# workspace cost), and before the action cost joined them (session 14)
EARLIER_DEFAULTS = ("_acost20", "_acost0")


EARLIER_NOTE = ("‡: no seed has run under today's defaults yet; the cell is the row of the newest earlier defaults "
                "that has one (`*_acost20`: sessions 37-48, action cost 0.2 and no workspace cost; `*_acost0`: before "
                "session 14, no action cost), and a mean marked ‡ includes such cells. ")


def headline_entry(kinds: dict, kind: str) -> tuple[dict | None, str]:
    """The row of ``kind`` under today's defaults, else under the newest earlier ones (marked ‡), else none."""
    if kind in kinds:
        return kinds[kind], ""
    for suffix in EARLIER_DEFAULTS:
        if kind + suffix in kinds:
            return kinds[kind + suffix], "‡"
    return None, ""


def headline_section(s: dict) -> list[str]:
    """The 8 Table I tasks under `c2r train single`'s defaults, one column per reward, against the paper."""
    tasks = [t for t in PAPER_SINGLE_TASK if any(headline_entry(s.get(t, {}), k)[0] for k in HEADLINE_KINDS)]
    if not tasks:
        return []
    earlier = {k for t in tasks for k in HEADLINE_COLUMNS if headline_entry(s[t], k)[1]}  # columns with a cell
    # from the earlier defaults
    lines = ["What `c2r train single --task T [--goal-only | --reward success] --seed S` gives with its defaults "
             "(for the classifier rewards, `video` and `goal_only`, the geometric mean of the shipped 80-task "
             "classifiers `builtin`, which scores the front camera's video, and `builtin-corner`, which scores the "
             "video of a camera at the table's front-left corner; the paper's robot look, 1000 episodes, 2 learner "
             "updates per episode, gripper cost 0.1, and with the classifier rewards (none with `success`) workspace cost 1.0, action cost 0.05 "
             "and exploration noise on the forces 0.05 of the goal's (`success`: 0.2), CEM in training and test; `video` learns goal-only for the "
             "first 500 episodes, rewarded by the task class's probability p, then goal and forces, rewarded by 1 + log10(p) / 4): final success on 20 held-out scenes by the task's own "
             "predicate, per seed, and in brackets the mean by the reference implementation's looser predicate. "
             "Rows `video`, `goal_only` and `success` of the all-runs table in `benchmarks/RESULTS.md`; CPU hours per run in the last column "
             "(processor time of the run and its workers; †: some seeds' figure is their wall time x 2 cores, "
             "an upper bound kept before session 11). "
             "Since session 49 the classifier rewards pay for the planned path outside the executor's workspace box "
             "(workspace cost 1.0) and a quarter of the action cost before (0.05, was 0.2): the `video` and `no_cem` "
             "seeds ran as `--set action_cost=0.05 workspace_cost=1.0 --tag ws_acost05`, today's defaults spelt out "
             "(run directories `{task}_{kind}_ws_acost05_s{seed}`), and their rows were moved to the plain names; "
             "the seeds of session 50 (every `goal_only` seed, and the other rows' newer ones: `command_per_seed` in "
             "the JSON) ran those defaults without `--set` or a tag (directories `{task}_{kind}_s{seed}`); "
             "the defaults of sessions 37-48 are the rows `video_acost20` (a column here), `no_cem_acost20` and "
             "`goal_only_acost20`. "
             "Since session 37 the classifier rewards read the front and corner cameras and explore the forces at a "
             "quarter of the noise: the `video`, `goal_only` and `no_cem` seeds ran as `--classifier builtin "
             "builtin-corner --set force_noise_scale=0.05 --tag corner_fn05`, which is today's defaults (run directories "
             "`{task}_{kind}_corner_fn05_s{seed}`), and their rows were moved to the plain names "
             "(`benchmarks/move_rows.py`); seeds run with no tag in sessions 37-48 (the same settings) are in "
             "`{task}_{kind}_s{seed}`. The defaults before, the front camera's classifier alone and the full force "
             "noise, are the rows `video_front` (the last column), `goal_only_front` and `no_cem_front`. "
             "Since session 26 the forces stage scores on log p (the goal stage on p; the stored rewards are "
             "converted at the switch). The `video_front` seeds ran as `--forces-reward-transform log --tag plog` "
             "(run directories `{task}_video_plog_s{seed}`); the "
             "default before that, p in both stages, is the row `video_p` (it ran as `--set action_cost=0.2 --tag acost`, "
             "directories `{task}_video_acost_s{seed}`), and `no_cem_p` is its CEM-off ablation. " + (EARLIER_NOTE if earlier else "") +
             "Some earlier seeds used `runs/cls80/compact.pt`, the full-precision "
             "original of `builtin` (rewards differ by < 1e-3; `classifier_per_seed` in the JSON), and their "
             "commands in RESULTS.md still spell those defaults out (`--set gripper_cost=0.1 --updates-per-episode 2.0 "
             "--tag cls80_grip_u2`, the rows' names then). "
             f"The last two reward columns are the video reward under earlier defaults: `{EARLIER_VIDEO_ROWS[0]}`, "
             f"sessions 37-48 (`--set action_cost=0.2 workspace_cost=0`), and `{EARLIER_VIDEO_ROWS[1]}`, sessions 26-36 "
             "(also `--classifier builtin --set force_noise_scale=0.2`).", "",
             "| task | paper | " + " | ".join(HEADLINE_COLUMNS) + " | CPU hours per run (" + " / ".join(HEADLINE_COLUMNS) + ") |",
             "|" + "---|" * (len(HEADLINE_COLUMNS) + 3)]
    means: dict[str, list[float]] = {k: [] for k in HEADLINE_COLUMNS}
    ref_means: dict[str, list[float]] = {k: [] for k in HEADLINE_COLUMNS}
    for t in tasks:
        cells, hours = [], []
        for k in HEADLINE_COLUMNS:
            e, mark = headline_entry(s[t], k)
            if e is None:
                cells.append("")
                hours.append("-")
                continue
            seeds = ", ".join(fmt(v) for v in e["per_seed"].values())
            ref = f" [{fmt(e['reference_success'])}]" if e.get("reference_success") is not None else ""
            cells.append(f"{fmt(e['success'])}{mark} ({seeds}){ref}")
            hours.append(f"{e['cpu_hours'] / max(1, len(e['per_seed'])):.2f}{wall_mark(e)}")
            means[k].append(e["success"])
            if e.get("reference_success") is not None:
                ref_means[k].append(e["reference_success"])
        lines.append(f"| {t} | {fmt(PAPER_SINGLE_TASK[t])} | " + " | ".join(cells) + f" | {' / '.join(hours)} |")
    mean_cells = [(f"{fmt(sum(v) / len(v))}{'‡' if k in earlier else ''} over {len(v)}"
                   + (f" [{fmt(sum(r) / len(r))} over {len(r)}]" if r else "")) if v else ""
                  for k, v, r in zip(HEADLINE_COLUMNS, means.values(), ref_means.values())]
    lines.append(f"| mean | {fmt(sum(PAPER_SINGLE_TASK.values()) / len(PAPER_SINGLE_TASK), 3)} over 8 | "
                 + " | ".join(mean_cells) + " | |")
    if (RESULTS / "single_task_curves.png").exists():
        lines += ["", "Learning curves of these rows (and `video_p`, p in both stages, the defaults before session 26): "
                      "success on the 20 held-out scenes at each evaluation, mean over seeds (bold) and per seed "
                      "(faint); `python benchmarks/plot_learning_curves.py`.", "",
                  "![Stage-1 learning curves](benchmarks/results/single_task_curves.png)"]
    return lines + [""]


# The settings set seed by seed against the defaults (benchmarks/compare_rows.py): the hypotheses and
# the ablations a reader asks about first, each as (base, row). Each ablation pairs against the defaults
# it ran on: those of sessions 37-48 (`video_acost20`), 26-36 (`video_front`), or before session 26, when
# the forces stage scored on p like the goal stage, `video_p`. Rows with fewer common seeds are left to the script.
PAIRED_ROWS = (("video_acost20", "video"), ("video", "no_cem"), ("video", "goal_only"), ("video", "success"),
               ("video_acost20", "video_ws30_noacost"), ("video_acost20", "video_ws_noacost"),
               ("video_front", "video_acost20"), ("video_acost20", "no_cem_acost20"),
               ("video_acost20", "goal_only_acost20"), ("video_acost20", "video_ac"),
               ("video_acost20", "video_2k"), ("no_cem_alr5", "video_alr5"), ("video_acost20", "video_alr5"),
               ("video_acost20", "video_hidden"), ("video_corner", "video_acost20"),
               ("video_p", "video_front"), ("video_front", "no_cem_front"), ("video_p", "no_cem_p"),
               ("video_front", "goal_only_front"), ("video_front", "video_side"),
               ("video_front", "video_corner"), ("video_front", "video_triple"),
               ("video_front", "video_fn05"),
               ("video_front", "video_x80"),
               *(("video_p", row) for row in ("video_anchor5", "video_anchor1", "video_handlook", "video_fingers",
                                              "video_gs0", "video_oracle10", "video_sigmoid", "video_log")))


# Pairs also compared on their learning curves (compare_rows.py --metric curve|at:EP): the paper's
# claim for CEM is about learning, so its pair is read at the first evaluation and over the whole curve too.
CURVE_PAIRS = {pair: ("at:256", "curve") for pair in (("video", "no_cem"), ("video_acost20", "no_cem_acost20"),
                                                       ("no_cem_alr5", "video_alr5"),
                                                       ("video_front", "no_cem_front"))}


def paired_lines(s: dict, metrics: tuple[str, ...] = ("success",)) -> list[str]:
    lines = []
    for base, other in PAIRED_ROWS:
        for metric in metrics + CURVE_PAIRS.get((base, other), ()):
            c = paired_comparison(s, base, other, metric)
            if c["summary"]["pairs"]:
                lines.append("- " + summary_text(c) + ".")
    return lines


def single_headline_section(s: dict) -> list[str]:
    paired = paired_lines(s)
    paired_text = (["Seed by seed against the defaults (the same task and seed under both settings; "
                    "`python benchmarks/compare_rows.py BASE ROW [--metric at:256|curve]`; by default the final "
                    "success, for CEM also at:256, the first evaluation, after 256 episodes, and curve, the mean "
                    "over the four evaluations). An ablation pairs against the defaults it ran on: `video` (since session 49), "
                    "`video_acost20` (sessions 37-48), `video_front` (sessions 26-36) or `video_p` (before session 26, p in both stages):", ""] + paired + [""]) if paired else []
    return ["### Stage 1: single-task learning", ""] + headline_section(s) + paired_text + [
        "Every stage-1 run (the ablations and earlier settings too), with its command, and the probes of "
        "what limits each task: [benchmarks/RESULTS.md](benchmarks/RESULTS.md#stage-1-every-run). What the "
        "runs showed: [docs/stage1-findings.md](docs/stage1-findings.md).", ""]


def single_section(s: dict) -> list[str]:
    commands = sorted({c for kinds in s.values() for e in kinds.values()
                       for c in (e["command"], *e.get("command_per_seed", {}).values())})
    lines = ["All runs. Success rate of the deterministic policy (actor + CEM) on 20 held-out scenes at the end of training "
             "(mean over seeds; per seed in brackets), by the task's success predicate. `video` learns from the "
             "classifier's score only, `success` from the predicate (H3), `goal_only` is the video reward without "
             "forces (H1), `no_cem` the video reward with CEM off in training and test (`no_cem_p` the same on p in both stages, see `_p`). A row named by its reward alone (`video`, "
             "`goal_only`, `success`) ran `c2r train single`'s defaults (above). Every row with a suffix is an "
             "earlier setting or an ablation and, unless its suffix says otherwise, ran 0.5 learner updates per "
             "episode, no gripper cost and the 20-task classifier `runs/cls20` (`_cls20v2` on 93 and 94, whose "
             "start had changed; `_u05`: a success-reward row of that setting). Suffixes: `refined*`: the video reward with the classifier "
             "refined during training on the policy's own episodes as negatives of the task's class (`c2r train single "
             "--refine`; `_dann` adds hand-vs-robot feature alignment and no negatives, `_fast` refines twice as often on "
             "the newest 150 episodes; own-episode AUC then uses the final refined classifier). A `_hand` suffix: "
             "the robot painted as the demonstrator in every frame (`--robot-look hand`); `_h5`: 5 critic heads, "
             "pessimism 2; `_no_cem`: CEM off (`--no-cem`); `_bg`: the classifier trained with outlier exposure on "
             "background clips (`runs/cls20bg`); `_cost`: `action_cost=0.2`; `_acost0`: the defaults before session 14, without the action cost (`--set action_cost=0`); `_acost`: `action_cost=0.2` on the defaults of then (`video`: moved to the plain row when it became a default; `success_acost`: the cost with the success reward, which it broke, so since session 15 the success reward runs without it); `_grip`: `gripper_cost=0.1` (only the gripper's change is priced); `_s02`: exploration sigma 0.2 (warm-up and start) decaying to 0.05; `_im0`: no self-imitation (`actor_imitation=0`); `_im50`: self-imitation ten times the default (`actor_imitation=50`; session 28); `_u2`: 2 learner updates per training episode (`--updates-per-episode 2`, now the default); `_3k`: 3000 episodes; `_2k`: 2000 episodes on today's defaults (`--episodes 2000 --tag 2k`; the goal stage and the noise's decay stretch over the budget, so its first 1000 episodes are not a 1000-episode run's; docs/stage1-findings.md, session 39); `_alr5`: `actor_lr=1e-5`, the paper's actor learning rate, a tenth of the default, with the critic's left at 1e-4, so the actor lags its critic and CEM has room to climb (`--set actor_lr=1e-5 --tag alr5`; `no_cem_alr5` the same with CEM off; docs/stage1-findings.md, sessions 40-41); `_motions`: `explore_motions=0.25` (a quarter of the forces stage's exploring episodes act a random key-pose motion); `_grip30`: `explore_gripper=0.3` (three tenths of the exploring episodes after warm-up keep the actor's arm and switch the gripper across the grasp threshold at a random step, 30-90 % of the episode, then lift the hand 0-12 cm; `DDPGConfig.gripper_switches`, session 47); `_grip60`: the same with `explore_gripper=0.6` (session 52); `_nogrip`: no gripper cost (`gripper_cost=0`); `_nm`: the classifier `runs/cls80nm` (the shipped one fine-tuned with near misses, see 'Eight tools'); `_nm32`: the classifier `runs/cls80nm32` (cls80nm fine-tuned again with near misses turned 32-60 degrees, classifier variants table); `_fpen`: `actor_force_penalty=1.0`; `_handlook`: the robot painted as the demonstrator (`--robot-look hand`) on today's defaults (the older `_hand` rows ran the settings of their time); `_handlook_motions`: the same with `explore_motions=0.25`; `_sigmoid`: the reference's reward transform, sigmoid(174 p - 2), instead of the probability (`--reward-transform sigmoid`; session 23); `_log`: the log transform, 1 + log10(p) / 4 (0 at p = 1e-4), instead of the probability (`--reward-transform log`; session 24); `_plog`: the probability in the goal stage and its log from the forces stage on, the stored rewards converted at the switch (`--forces-reward-transform log`; session 25; the default since session 26, when the row moved to `video`); `_p`: the defaults before session 26, the probability p in both stages (`--forces-reward-transform prob`; `video_p` is the old `video` row, `no_cem_p` the old `no_cem`); every row with forces and the video reward from before session 26 ran p in both stages unless its suffix says otherwise (`_log`, `_sigmoid`); `_img`: the reward is the geometric mean of the builtin and `runs/img_end2/image.pt`, an image (first + last frame) classifier of 20 drop, hold and put tasks at the camera's own resolution (`--classifier builtin runs/img_end2/image.pt`; docs/stage1-findings.md, session 23); `_side`: the reward is the geometric mean of the builtin, which scores the front camera's video, and `runs/cls80side`, the builtin fine-tuned for 10 epochs on the same demonstrations filmed from the side camera (`data/side`), which scores each episode's side view (`--classifier builtin builtin-side`; the first seeds of `video_side`, seeds 0-1 and 42's and 93's 0-3, read `runs/cls80side/compact.pt`, the full-precision original of the shipped `builtin-side`: `classifier_per_seed` in the JSON; docs/stage1-findings.md, sessions 27-28); `_corner`: as `_side`, but the second member is `runs/cls80corner`, the builtin fine-tuned for 10 epochs on the same demonstrations filmed from a camera of one's own at the table's front-left corner (`data/corner`, `--camera 1,0.65,0.7:0.5,0.05,0.05`), which sees both the front camera's axis and the pulls' axis sideways (`--classifier builtin builtin-corner`; the session-28 seeds, seed 0 and 42's, 87's, 93's and 94's others, read `runs/cls80corner/compact.pt`, the full-precision original of the shipped `builtin-corner`, the later ones `builtin-corner` itself: `classifier_per_seed` in the JSON; docs/stage1-findings.md, sessions 28-29); `_triple`: the reward is the geometric mean of three members, the builtin (front camera), `builtin-side` and `builtin-corner`, each scoring its own camera's view (`--classifier builtin builtin-side builtin-corner`; docs/stage1-findings.md, session 30); `_fn05`: `force_noise_scale=0.05`, the forces stage's exploration noise on the forces a quarter of the default's (0.2 of the goal dimensions' relative noise; `--set force_noise_scale=0.05`; docs/stage1-findings.md, session 31); `_ts42`: the reward is the geometric mean of `runs/cls80twoside42` and `runs/cls80twoside42corner`, the builtin and `builtin-corner` fine-tuned for 8 epochs on 8 demonstrations per task, background clips and 48 scaled near misses of 42, its carry towards the box scaled 0.3-2.0 and kept when the predicate fails, short or shoving the box (`c2r demos generate --near-miss-scale 0.3 2.0`, `data/twoside42_front` and `_corner`; `--classifier runs/cls80twoside42/compact.pt runs/cls80twoside42corner/compact.pt --tag ts42`; docs/stage1-findings.md, session 42); `_hidden`: neither the robot nor the demonstrator is drawn, so the reward sees what the objects do and nothing of who does it: the reward is the geometric mean of `runs/cls80hidden` and `runs/cls80hiddencorner`, the builtin and `builtin-corner` fine-tuned for 20 epochs on 12 demonstrations per task whose hand acts unseen, 3 background clips per background task and 8 hold-on near misses per letting-go task (`c2r demos generate --hide-actor`, `data/hidden_front` and `_corner`), and every episode is filmed without the robot (`--robot-look objects --classifier runs/cls80hidden/compact.pt runs/cls80hiddencorner/compact.pt --tag hidden`; docs/stage1-findings.md, session 44); `_zoom40`: the reward is `runs/cls80zoom40` alone, the builtin fine-tuned on demonstrations filmed by a camera close to the put, on the robot's right 0.6 m from it (`--camera 0.52,-0.42,0.46:0.52,0.06,0.12`, `data/hand_zoom`: 12 demonstrations per task, 3 background clips per background task, 8 hold-on near misses per letting-go task; 20 epochs, `runs/cls80zoom`), then for 8 more epochs with 104 and 105 at 40 demonstrations and 40 hold-ons each; every episode is scored from that camera (`--classifier runs/cls80zoom40/compact.pt --tag zoom40`; docs/stage1-findings.md, session 46; that camera's aim put the resting block at the bottom edge of the classifier's crop, so it never saw the block left on the table); `_zoom40pair`: the builtin (front camera) and `runs/cls80zoom40`, each scoring its own camera's view (`--classifier builtin runs/cls80zoom40/compact.pt --tag zoom40pair`); `_zoomb`: the reward is `runs/cls80zoomb` alone, the same close camera aimed at the table (`--camera 0.52,-0.42,0.40:0.52,0.04,0.03`, the resting block in the middle of the crop), the builtin fine-tuned for 24 epochs on `data/hand_zoomb` (12 demonstrations per task, 3 background clips per background task, 8 hold-on near misses per letting-go task, 104 and 105 at 40 demonstrations and 40 hold-ons) (`--classifier runs/cls80zoomb/compact.pt --tag zoomb`; docs/stage1-findings.md, session 46); `_zoomb51`: `runs/cls80zoomb` made again by the same recipe in session 51 (validation top-1 0.913), on today's defaults (`--classifier runs/cls80zoomb/compact.pt --tag zoomb51`; docs/stage1-findings.md, session 51); `_zoomt52`: `runs/cls80zoomt`, the `_zoomb51` recipe with 40 turned near misses each of 104 and 105 (the put turned 40-80 degrees off its line, set down and let go beside or in front of the box instead of behind it; `data/zoomb_turn`, merged with `data/hand_zoomb` by `c2r demos merge`) in the background split too, validation top-1 0.884, on today's defaults (`--classifier runs/cls80zoomt/compact.pt --tag zoomt52`; docs/stage1-findings.md, session 52); `_x80`: the classifier `runs/cls80x`, the builtin fine-tuned for 5 epochs on the training split (64 per task) of 80 fresh demonstrations per task and 25 background clips per background class (`data/demos_x80`; `--classifier runs/cls80x/compact.pt`; docs/stage1-findings.md, session 34); `_ac`: `actor_input=critic`, the actor's heads read the critic's task embedding (detached) instead of the actor's own encoder, whose image features end the same on every scene (`benchmarks/scene_probe.py`; `--set actor_input=critic`; `video_ac`'s seeds 0-3 ran as `--classifier builtin builtin-corner --set force_noise_scale=0.05 actor_input=critic --tag corner_fn05_ac`, today's defaults and the change, directories `42_video_corner_fn05_ac_s*`, seeds 4-7 as `--set actor_input=critic --tag ac`, the same settings, directories `42_video_ac_s*`; docs/stage1-findings.md, session 36); `_front`: the defaults of sessions 26-36, the front camera's classifier alone (`--classifier builtin`) and the full force noise (`--set force_noise_scale=0.2`); every row with a suffix from before session 37 ran those two, unless its suffix says otherwise (`_side`, `_corner`, `_triple`, `_fn05`, `_x80`, `_img`, `_ens`, ...), since `--set` and `--classifier` spelt out only what differed from the defaults of its time; `_gs0`: `--goal-stage 0`, the forces act from the first episode (no goal-only first half); `_oracle10`: `--oracle-explore 0.1`, an ablation that uses task knowledge: a tenth of the exploring episodes (warm-up included) act the task's oracle, its motion script as goal + forces, with the goal perturbed by 0.05 of its half range, and the video reward scores them like any other; `_nocost`: neither the action cost nor the gripper cost (`--set gripper_cost=0 action_cost=0`); `_noacost`: no action cost, the gripper cost kept (`--set action_cost=0`; session 47); `_acost20`: the defaults of sessions 37-48, action cost 0.2 and no workspace cost (rows moved from the plain names in session 49); `_ws_acost05`: workspace cost 1.0 and action cost 0.05, today's defaults spelt out (moved to the plain names); `_ws`: `workspace_cost=1.0` (the actor and CEM pay for the part of the planned path that lies outside the executor's workspace box, which the executor would clip: under the table, behind the arm's x limit; `DDPGConfig.workspace_cost`, session 48); `_fingers`: the classifier `runs/cls80fingers`, the shipped one fine-tuned for 8 epochs on `data/fingers` (12 new demonstrations per task in which the hand fans its fingers out as it opens; that hand is on the git branch `fingers`, not merged: it changed nothing measured, docs/stage1-findings.md); `_anchor5`, `_anchor1`: `goal_anchor=5`, `=1` (the forces stage's actor and CEM pay 5 (1) x the mean squared distance of the goal, relative to its half range, from the goal stage's final actor's goal: the reference's pull of the goal towards the stage-1 goal); `_ens`: an ensemble reward, the geometric "
             "mean of `runs/cls20`'s and `runs/cls20v2`'s task-class probability (`--classifier A B`); `_cls80`: the classifier of all 80 "
             "tasks (`runs/cls80`, shipped as `--classifier builtin`). Paper: the single-task experts of Table I. "
             "CPU hours: the processor time of the runs and their simulation workers, summed over seeds (†: some "
             "seeds ran before session 11, whose figure is their wall time x 2 cores, an upper bound that "
             "overstates a run that shared the machine). *Own-episode AUC*: how well the reward ranked the learner's own "
             "training episodes that met the predicate above those that did not (seed 0; in brackets, how many of "
             "its training episodes succeeded): 0.5 means the reward could not tell them apart. *Reference "
             "predicate*: the same final evaluation judged by the reference implementation's looser predicate "
             "(`c2r tasks list`; e.g. 87: held and moved > 10 cm left, with no cone or lift limit), which the "
             "paper's figures used; filled in for earlier runs by `python benchmarks/reference_predicate_eval.py`. "
             "*Selected by the reward*: the test success of the checkpoint whose mean reward on 20 separate "
             "validation scenes was highest among the evaluations (`selected.pt`, `c2r eval --checkpoint selected`; until session 50 its default, now the final policy; "
             "no success predicate is used to choose it); empty for runs from before it existed. *Best during "
             "training*: the best test success of any evaluation, an optimistic figure. "
             "Commands:", ""]
    lines += [f"    {c}" for c in commands] + [""]
    lines += ["| task | reward | final success | reference predicate | selected by the reward | best during training | paper | episodes | CPU hours | own-episode AUC | curve, seed 0 (episode: success) |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    video, video_ref = [], []
    for task, kinds in sorted(s.items(), key=lambda kv: int(kv[0])):
        for kind, e in kinds.items():
            seeds = e.get("per_seed", {})
            per = per_seed_text(seeds)
            curve0 = next(iter(e.get("curves", {}).values()), [])
            curve = ", ".join(f"{ep}: {sr:.2f}" for ep, sr, _ in curve0)
            paper = fmt(PAPER_SINGLE_TASK[task]) if kind == "video" and task in PAPER_SINGLE_TASK else ""
            if kind == "video" and task in PAPER_SINGLE_TASK:
                video.append(e["success"])
                if e.get("reference_success") is not None:
                    video_ref.append(e["reference_success"])
            ref = fmt(e["reference_success"]) if e.get("reference_success") is not None else ""
            own = next(iter(e.get("own_episodes", {}).values()), {})
            auc = ""
            if own and not kind.startswith("success"):
                auc = f"{fmt(own.get('reward_auc_own_episodes'))} ({own['train_successes']})"
            elif own:
                auc = f"- ({own['train_successes']})"
            sel = e.get("selected_per_seed", {})
            sel_text = fmt(e["selected_success"]) + per_seed_text(sel) if sel else ""
            lines.append(f"| {task} | {kind} | {fmt(e['success'])}{per} | {ref} | {sel_text} | {fmt(e['best_success'])} | {paper} | "
                         f"{e['episodes']} | {e['cpu_hours']:.2f}{wall_mark(e)} | {auc} | {curve} |")
    table1 = [str(t) for t in PAPER_SINGLE_TASK]
    complete = [k for k in s.get(table1[0], {}) if all(k in s.get(t, {}) for t in table1)]
    if complete:
        lines += ["", "Mean final success over the 8 Table I tasks, for every configuration run on all 8 "
                      "(own predicate / the reference implementation's predicate):", ""]
        for k in complete:
            own = [s[t][k]["success"] for t in table1]
            ref = [s[t][k].get("reference_success") for t in table1]
            ref_text = fmt(sum(ref) / len(ref)) if all(r is not None for r in ref) else "-"
            sel = [s[t][k].get("selected_success") for t in table1]
            sel_text = (f"; the checkpoint selected by the validation reward: {fmt(sum(sel) / len(sel))}"
                        if all(v is not None for v in sel) else "")
            lines.append(f"- `{k}`: {fmt(sum(own) / len(own))} / {ref_text}{sel_text}")
    paired = paired_lines(s, ("success", "reference", "selected"))
    if paired:
        lines += ["", "Paired seed by seed (`python benchmarks/compare_rows.py BASE ROW [--metric "
                      "success|reference|selected|curve|at:EP]`; success: our predicate, reference: the reference "
                      "implementation's, selected: the checkpoint the validation reward chose, curve: the mean "
                      "success over the run's evaluations, at:EP: the evaluation after EP episodes):", ""] + paired
    if video:
        lines += ["", f"Video reward, mean final success over the {len(video)} Table I tasks measured: "
                      f"{fmt(sum(video) / len(video))} (paper's experts on all 8: 0.745)"
                      + (f"; by the reference's predicate: {fmt(sum(video_ref) / len(video_ref))} over {len(video_ref)}."
                         if video_ref else ".")]
    return lines + [""]


def classifier_variants_section(variants: dict[str, dict]) -> list[str]:
    """One row per classifier_*.json: another classifier, or the robot filmed with another look."""
    tasks = [40, 42, 86, 87, 93, 94, 104, 105]
    lines = ["#### Classifier variants on the Table I tasks (`benchmarks/results/classifier_*.json`)", "",
             "Reward fidelity (ROC AUC of the video reward, successful vs failed robot episodes: oracle, perturbed "
             "oracle, random) per task. `cls20v2`: the 20-task classifier retrained after 93/94's start changed; "
             "`cls20bg`: the same data plus 200 background clips, with outlier exposure (`--background-weight 0.5`); "
             "`cls80`: all 80 tasks (`data/demos78`, 40 demonstrations each, 675 background clips), warm-started from cls20bg; "
             "`builtin`: cls80 as shipped (float16); `cls80nm`: builtin fine-tuned for 8 epochs (lr 3e-4, outlier "
             "exposure 0.5) on `data/nm80`: 10 new demonstrations per task, 108 background clips and 296 near misses "
             "(`c2r demos generate --near-miss-per-task 6`: the task's motion turned 40-80 degrees, failing its "
             "predicate); `cls80nm32`: cls80nm fine-tuned the same way on `data/nm32`: 10 new demonstrations per task, "
             "108 background clips and 393 near misses turned 32-60 degrees (`--near-miss-per-task 8 --near-miss-turn 32 60`), "
             "the range where the policies' diagonals lie; `cls80x`: builtin fine-tuned for 5 epochs (lr 3e-4, outlier exposure 0.5) "
             "on `data/demos_x80`: 80 fresh demonstrations per task (64 in its training split) and 25 background clips per "
             "background class (session 34). Held-out top-1 is on each file's own `--data` validation split. *Direction AUC*: the "
             "robot oracle's successes against its own motion turned 40-80 degrees about the hand's start (failing "
             "the predicate), mean over the 8 tasks (files from before it existed: -). "
             "Look: how the robot's episodes were filmed. Robot top-1: the oracle's videos classified right, over the 8 "
             "tasks (classifier.json: over its 20). These episodes are the oracle's and its perturbations: "
             "every row separates them well, yet policies found motions that fool each classifier (the "
             "own-episode AUC of the stage-1 table is the telling figure). Commands: " + "; ".join(
                 f"`{v['command']}`" for k, v in variants.items() if k != "classifier.json"), "",
             "| file | classifier | look | held-out top-1 | robot top-1 | " + " | ".join(f"AUC {t}" for t in tasks)
             + " | direction AUC |",
             "|---|---|---|---|---|" + "---|" * len(tasks) + "---|"]
    for name, v in variants.items():
        auc = v.get("fidelity_auc", {})
        direction = [x for x in v.get("direction_auc", {}).values() if x is not None]
        lines.append(f"| {name} | `{v.get('ckpt', '-')}` | {v.get('robot_look', 'robot')} | {fmt(v['heldout_top1'])} | "
                     f"{fmt(v['robot_top1'])} | " + " | ".join(fmt(auc.get(str(t))) for t in tasks)
                     + f" | {fmt(float(np.mean(direction))) if direction else '-'} |")
    return lines + [""]


def fooling_section(f: dict) -> list[str]:
    """fooling_probe.json: old final policies' failures, scored by the classifier they fooled and by others."""
    names = sorted({c for row in f.values() for c in row["classifiers"]})
    lines = ["#### Do other classifiers see through a policy's fooling motions? (`benchmarks/results/fooling_probe.json`)", "",
             "Final policies of runs that failed, on held-out scenes, and the oracle on the same scenes; mean "
             "task-class score of the policy's failures / of the oracle, per classifier. A fooled classifier scores "
             "the failures near the oracle. Command: `" + next(iter(f.values()))["command"] + "`.", "",
             "| run | task | policy success | " + " | ".join(f"`{n}` failures / oracle" for n in names) + " |",
             "|---|---|---|" + "---|" * len(names)]
    for run, row in f.items():
        cells = [f"{fmt(row['classifiers'][n]['policy_failures'], 3)} / {fmt(row['classifiers'][n]['oracle'], 3)}"
                 if n in row["classifiers"] else "" for n in names]
        lines.append(f"| `{run}` | {row['task']} | {fmt(row['policy_success'])} | " + " | ".join(cells) + " |")
    return lines + [""]


def limits_section(f: dict) -> list[str]:
    """limits_probe.json: a stage-1 policy against an action that does the task, under the reward."""
    rows = [r for looks in f.values() for r in looks.values()]
    commands = sorted({r["command"] for r in rows})
    lines = ["#### Reward or learner: what limits each task? (`benchmarks/results/limits_probe.json`)", "",
             "A stage-1 policy and a *reference* action that does the task (`benchmarks/limits_probe.py`) act on the "
             "same held-out scenes; the classifier scores both. Reference `goal`: one constant goal-only action, set "
             "against a goal-only policy (its selected checkpoint). Reference `oracle`: the task's motion script, the "
             "one the demonstrations follow (for a put: carry, lower, let go, lift the hand away), fitted to goal + "
             "forces, so an action of the full action space, set against a policy with forces (the final checkpoint "
             "of seed 1 of the `video_acost0` row, the defaults before the action cost, or of seed 0 of today's `video` "
             "row: the `*_video_acost_s0` runs). *Preferred*: the fraction of scenes where the reward pays the reference more than "
             "the policy's action. Limit: `learner` when that is at least 2/3 (a better optimiser of this reward "
             "would find the success), `reward` when at most 1/3 (it would not), `none` when the policy already "
             "succeeds (>= 0.8). Look: how the videos were filmed (the policy always sees the look it was trained "
             "with). `learner` compares the reference with one policy only: the `video_oracle10` runs (session 20, "
             "docs/stage1-findings.md) showed the learner the oracle about a hundred times per run, and on 42, 104 "
             "and 105 it climbed past it to motions the reward pays as much or more (or that cost less), so there "
             "the reward is the limit after all. Commands:", ""]
    lines += [f"    {c}" for c in commands] + [""]
    lines += ["| task | reference | policy run | classifier | look | policy success | policy reward | reference success | "
              "reference reward | preferred | limit |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in sorted(rows, key=lambda r: (r["task"], r.get("reference", "goal"), r["look"] != "robot", r["run"], r["command"])):
        run = r["run"].rsplit("/", 1)[-1]
        words = r["command"].split()
        classifier = words[words.index("--classifier") + 1] if "--classifier" in words else "?"
        lines.append(f"| {r['task']} | {r.get('reference', 'goal')} | `{run}` | `{classifier}` | {r['look']} | "
                     f"{fmt(r['policy_success'])} | {fmt(r['policy_reward'], 3)} | "
                     f"{fmt(r['reference_goal_success'])} | {fmt(r['reference_goal_reward'], 3)} | "
                     f"{fmt(r['reference_preferred'])} | {r['limit']} |")
    return lines + [""]


def replay_section(f: dict) -> list[str]:
    """benchmarks/replay_probe.py: what each run's own training episodes were paid, per classifier."""
    rows = [(t, key, r) for t, runs in sorted(f.items(), key=lambda kv: int(kv[0])) for key, r in sorted(runs.items())]
    commands = sorted({r["command"] for _, _, r in rows})
    lines = ["#### What did a run's reward pay for? Its training episodes rescored (`benchmarks/results/replay_probe.json`)", "",
             "A stage-1 run's training episodes replayed from its replay buffer (a random sample, its best-paid by "
             "its own reward, and all its successes; the same physics and filming as in training) and scored by "
             "each classifier: the task's class probability p. *AUC*: how well p ranks the successes above the "
             "failures (0.5: not at all). *Top 8*: of the 8 episodes that classifier pays most, how many succeed "
             "and how many still hold the object at the end. *Class seen*: the classifier's top class on the "
             "best-paid episode, and on the successes. A learner climbs towards what its own episodes were paid "
             "most, so where the top 8 hold no success, a better optimiser of this reward would not succeed "
             "either. Commands:", ""]
    lines += [f"    {c}" for c in commands] + [""]
    lines += ["| task | run | classifier | episodes (successes) | AUC | p successes | p failures | p max | top 8: successes / held | class seen: best-paid; successes |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for t, key, r in rows:
        for ckpt, c in r["classifiers"].items():
            seen = f"{c['best_paid_top_class']}; {', '.join(c['successes_top_class']) or '-'}"
            lines.append(f"| {t} | `{key}` | `{ckpt}` | {r['episodes']} ({r['successes']}) | {fmt(c['auc'])} | "
                         f"{fmt(c['p_success_mean'], 3)} | {fmt(c['p_failure_mean'], 3)} | {fmt(c['p_max'], 3)} | "
                         f"{c['top8_successes']} / {c['top8_held_at_end']} | {seen} |")
    return lines + [""]


def depth_section(f: dict) -> list[str]:
    """depth_probe.json: the reward of each task's straight motion shifted along the camera's axis."""
    rows = [(name, int(task), e) for name, tasks in f.items() for task, e in tasks.items()
            if not task.startswith(("policy:", "scale:", "policy_scale:", "policy_scale_noise:"))]
    scaled = [(name, int(key.split(":")[1]), e) for name, tasks in f.items() for key, e in tasks.items()
              if key.startswith("scale:")]
    policies = [(name, key.split(":")[1], e) for name, tasks in f.items() for key, e in tasks.items()
                if key.startswith("policy:")]
    commands = sorted({e["command"] for _, _, e in rows})
    offsets = list(next(iter(rows))[2]["offsets"])
    lines = ["#### Does the reward see motion along the camera's axis? (`benchmarks/results/depth_probe.json`)", "",
             "Each task's reference goal (the constant goal-only action of the limits probe, which meets the "
             "predicate) acts on the same held-out scenes with its goal moved along world x, the camera's axis "
             "(+: towards the camera), and the classifier scores each video (`benchmarks/depth_probe.py`). Each "
             "cell: the mean reward, then in brackets the success by our predicate / the reference implementation's. "
             "*Bias*: the reward at +10 cm minus the reward at 0; > 0 means the reward pays a drift towards the "
             "camera, the failure of 42 and 86 seed 3 with forces. Commands:", ""]
    lines += [f"    {c}" for c in commands] + [""]
    lines += ["| classifier | task | " + " | ".join(f"x {o} m" for o in offsets) + " | bias |",
              "|---|---|" + "---|" * (len(offsets) + 1)]
    for name, task, e in sorted(rows, key=lambda r: (r[1], r[0] != "builtin", r[0])):
        cells = [f"{fmt(v['reward'], 3)} ({fmt(v['success'])}/{fmt(v['reference_success'])})" for v in e["offsets"].values()]
        lines.append(f"| {name} | {task} | " + " | ".join(cells) + f" | {e['bias_towards_camera']:+.3f} |")
    if scaled:
        factors = list(scaled[0][2]["scales"])
        lines += ["", "The same reference goals with their displacement scaled (`--scales`): does the reward pay the "
                  "motion's length? (42's predicate needs the block 10 cm closer and the box left in place; the "
                  "reference goal carries it 13 cm.) Commands:", ""]
        lines += [f"    {c}" for c in sorted({e["command"] for _, _, e in scaled})] + [""]
        lines += ["| classifier | task | " + " | ".join(factors) + " | best |", "|---|---|" + "---|" * (len(factors) + 1)]
        for name, task, e in sorted(scaled, key=lambda r: (r[1], r[0] != "builtin", r[0])):
            cells = [f"{fmt(v['reward'], 3)} ({fmt(v['success'])}/{fmt(v['reference_success'])})" for v in e["scales"].values()]
            lines.append(f"| {name} | {task} | " + " | ".join(cells) + f" | {e['best_scale']} |")
    lines += policy_scale_lines(f)
    lines += policy_scale_noise_lines(f)
    if not policies:
        return lines + [""]
    xs = [k for k in policies[0][2]["rows"] if k != "own"]
    lines += ["", "The same question for trained policies with forces (`--policy RUN`): the run's final actions as they are "
              "(*own*, with the mean goal x the policy chose), then with only the goal's x replaced. *Limit*: `reward` "
              "when the reward pays the policy's own action more than every replacement that meets our predicate on "
              "at least 0.8 of the scenes (a better optimiser of this reward would not succeed), else `learner`. "
              "Runs `*_video_s*` are seeds of the stage-1 table's `video_acost0` row (no action cost), "
              "`*_video_acost_s*` of today's `video` row. Commands:", ""]
    lines += [f"    {c}" for c in sorted({e["command"] for _, _, e in policies})] + [""]
    lines += ["| classifier | run | goal x | own | " + " | ".join(f"x {k} m" for k in xs) + " | limit |",
              "|---|---|---|---|" + "---|" * (len(xs) + 1)]
    for name, run, e in sorted(policies, key=lambda r: (r[2]["task"], r[1], r[0] != "builtin")):
        own, ok = e["rows"]["own"], e["best_meeting_predicate"]
        limit = "reward" if ok is None or own["reward"] > e["rows"][ok]["reward"] else "learner"
        cells = [f"{fmt(e['rows'][k]['reward'], 3)} ({fmt(e['rows'][k]['success'])})" for k in xs]
        lines.append(f"| {name} | `{run}` | {e['goal'][0]:+.2f} | {fmt(own['reward'], 3)} ({fmt(own['success'])}) | "
                     + " | ".join(cells) + f" | {limit} |")
    return lines + [""]


def policy_scale_lines(f: dict) -> list[str]:
    """depth_probe.json's ``policy_scale:`` entries: a policy's own action with its goal's horizontal displacement
    scaled, each with the reward and the critic's own value of it (is the policy short of its reward, or of its critic?)."""
    runs = [(name, key.split(":")[1], e) for name, tasks in f.items() for key, e in tasks.items()
            if key.startswith("policy_scale:")]
    if not runs:
        return []
    keys = list(runs[0][2]["rows"])
    lines = ["", "Trained policies' own actions with the goal's horizontal displacement scaled, the forces unchanged "
             "(`--policy RUN --scales`). Each cell: the reward p (our predicate's success; the critic's value of the "
             "action, heads' mean Q minus the action cost, on the forces stage's log scale). Where the reward rises "
             "and the critic does not, the critic keeps the policy off it. Commands:", ""]
    lines += [f"    {c}" for c in sorted({e["command"] for _, _, e in runs})] + [""]
    lines += ["| classifier | run | " + " | ".join(keys) + " | best (reward) |", "|---|---|" + "---|" * (len(keys) + 1)]
    for name, run, e in sorted(runs, key=lambda r: (r[2]["task"], r[1], r[0])):
        cells = [f"{fmt(v['reward'], 3)} ({fmt(v['success'])}; {fmt(v.get('critic'), 3)})" for v in e["rows"].values()]
        lines.append(f"| {name} | `{run}` | " + " | ".join(cells) + f" | {e['best']} |")
    return lines


def policy_scale_noise_lines(f: dict) -> list[str]:
    """depth_probe.json's ``policy_scale_noise:`` entries: the scaled actions again with the learner's exploration
    noise on the forces, on the goal's other dimensions, or on all of it (does exploration hide the length signal?)."""
    runs = [(name, key.split(":")[1], e) for name, tasks in f.items() for key, e in tasks.items()
            if key.startswith("policy_scale_noise:")]
    lines = []
    for name, run, e in sorted(runs, key=lambda r: (r[2]["task"], r[1], r[0])):
        scales = [k for k in e["rows"] if "+" not in k]
        suffixes = ["", "+forces", "+goal", "+all"]
        lines += ["", f"`{run}` under {name}, its scaled actions with the learner's exploration noise at sigma "
                  f"{e['noise_sigma']:g} added (`{e['command']}`; the same draws at every scale): the reward p "
                  "(success; critic) without noise, with it on the forces only, on the goal's dimensions other than "
                  "x and y, and on all of it.", "",
                  "| scale | " + " | ".join(x.lstrip("+") or "no noise" for x in suffixes) + " |", "|---|" + "---|" * len(suffixes)]
        for k in scales:
            cells = [e["rows"].get(k + x) for x in suffixes]
            lines.append(f"| {k} | " + " | ".join(f"{fmt(v['reward'], 3)} ({fmt(v['success'])}; {fmt(v['critic'], 3)})"
                                                   if v else "" for v in cells) + " |")
    return lines


PUT_VARIANTS = ("script", "no_lift", "straight_down", "straight_down_no_lift", "release_above", "slow_lower",
                "goal_only", "hold_on", "hold_at_spot", "put_beside", "goal_only_hold")  # the last four fail the predicate


def put_section(f: dict) -> list[str]:
    """put_probe.json: what each classifier (or ensemble) pays variants of a put, robot look / hand look."""
    commands = sorted({row["command"] for tasks in f.values() for variants in tasks.values() for row in variants.values()})
    lines = ["#### What the reward pays in a put (`benchmarks/results/put_probe.json`)", "",
             "Variants of the put script (carry above the spot, lower, let go, lift away) act as explicit paths of the "
             "robot's hand on 8 held-out scenes (`benchmarks/put_probe.py`); `goal_only` is the limits probe's constant "
             "goal-only put, `goal_only_hold` the same goal with the gripper kept shut (set down, held). The first "
             "seven meet the task's predicate, the last four (hold on, held at the spot, 15 cm beside, goal only hold) "
             "fail it. Each cell: the mean reward under the robot look / the hand look (`-`: not measured). "
             "A reward that knows the concept pays the first seven above the last four. A classifier marked *(objects "
             "look)* learnt from clips whose hand is not drawn, and its cells are the objects look's alone (the robot not "
             "drawn: `--looks objects`). Commands:", ""]
    lines += [f"    {c}" for c in commands] + [""]
    lines += ["| classifier | task | " + " | ".join(v.replace("_", " ") for v in PUT_VARIANTS) + " |",
              "|---|---|" + "---|" * len(PUT_VARIANTS)]

    def looks_of(rows: dict) -> tuple[str, ...]:  # robot / hand, or the objects look alone
        drawn = any(k.startswith(("robot_", "hand_")) for k in rows)
        return ("robot", "hand") if drawn or not any(k.startswith("objects_") for k in rows) else ("objects",)

    def cell(rows: dict, variant: str) -> str:
        return " / ".join(fmt(rows[f"{look}_{variant}"]["reward"], 3) if f"{look}_{variant}" in rows else "-"
                          for look in looks_of(rows))

    for name, tasks in f.items():
        for task, rows in sorted(tasks.items()):
            mark = " *(objects look)*" if looks_of(rows) == ("objects",) else ""
            lines.append(f"| {name}{mark} | {task} | " + " | ".join(cell(rows, v) for v in PUT_VARIANTS) + " |")
    return lines + [""]


def probe_head(title: str, text: str, commands: list[str]) -> list[str]:
    """A probe section's heading, its paragraph and the commands that made its rows, indented as code."""
    return [title, "", text, ""] + [f"    {c}" for c in commands] + [""]


def hold_section(f: dict) -> list[str]:
    """hold_probe.json: a put against the same put never let go, on fresh clips of the demonstrator's hand."""
    commands = sorted({e["command"] for sets in f.values() for e in sets.values()})
    lines = probe_head("#### A put or a put never let go, on the demonstrator's own clips (`benchmarks/results/hold_probe.json`)",
             "Fresh demonstrations of 104 and 105 and hold-on near misses of the same tasks (the script with the gripper "
             "never opening, so the block goes back up with the hand; `c2r demos generate --tasks 104 105 --per-task 8 "
             "--near-miss-per-task 8 --near-miss-raise 0 0 --seed 99`, a seed no classifier trained on), each scored "
             "with the probability of its task's class (`benchmarks/hold_probe.py`). *AUC*: the chance that a put is "
             "paid more than a hold on (0.5: the classifier cannot tell them apart). Commands:", commands)
    lines += ["| classifier | clips | task | put | hold on | AUC |", "|---|---|---|---|---|---|"]
    for name, sets in f.items():
        for data, e in sets.items():
            for task, row in sorted((k, v) for k, v in e.items() if k != "command"):
                lines.append(f"| {name} | {data} | {task} | {fmt(row['put'], 3)} | {fmt(row['hold_on'], 3)} | "
                             f"{fmt(row['auc'])} |")
    return lines + [""]


def transform_section(f: dict) -> list[str]:
    """transform_probe.json: a motion cut short, paid under each reward transform."""
    commands = sorted({e["command"] for tasks in f.values() for e in tasks.values()})
    lines = probe_head("#### The reward transforms on a motion cut short (`benchmarks/results/transform_probe.json`)",
             "Each task's constant goal-only action that meets its predicate acts on 8 held-out scenes with its motion "
             "scaled (`benchmarks/transform_probe.py`); the classifier's probability p of the task's class is mapped by "
             "each stage-1 reward transform: `prob` (p, the default), `sigmoid` (the reference's sigmoid(174 p - 2)) "
             "and `log`. Each cell: success, then prob / sigmoid / log. *Margin*: the best-paid failing scale minus "
             "the least-paid succeeding one, per transform (>= 0: a cut-short failure is paid as much as the task). "
             "Commands:", commands)
    scales = list(next(iter(next(iter(f.values())).values()))["scales"])
    lines += ["| classifier | task | " + " | ".join(f"x {k}" for k in scales) + " | margin prob / sigmoid / log |",
              "|---|---|" + "---|" * (len(scales) + 1)]
    for name, tasks in f.items():
        for task, e in sorted(tasks.items(), key=lambda kv: int(kv[0])):
            cells = [f"{fmt(v['success'])}: {fmt(v['prob'], 3)} / {fmt(v['sigmoid'])} / {fmt(v['log'])}"
                     for v in e["scales"].values()]
            m = e.get("failure_minus_success")
            margin = " / ".join(f"{m[t]:+.3f}" for t in ("prob", "sigmoid", "log")) if m else "-"
            lines.append(f"| {name} | {task} | " + " | ".join(cells) + f" | {margin} |")
    return lines + [""]


CEM_VARIANTS = {"64/6/0.1/best": "CEM (default)", "64/6/0.1/mean": "CEM, elite mean", "256/10/0.3/best": "CEM, wide",
                "256/12/0.4/best": "CEM, wider", "256/12/0.4/best/k0": "CEM, wider, on the heads' mean"}


def cem_section(f: dict) -> list[str]:
    """cem_probe.json: one checkpoint acting with the actor alone and with actor + CEM, scene by scene."""
    def variant(r: dict) -> str:
        c = r["cem"]
        k = f"/k{c['pessimism']:g}" if c.get("pessimism") not in (None, 1.0) else ""  # not the default
        return f"{c['samples']}/{c['elites']}/{c['init_sigma']}/{c.get('pick', 'best')}{k}"

    by_run: dict[str, dict[str, dict]] = {}
    for r in f.values():
        by_run.setdefault(r["run"], {})[variant(r)] = r
    variants = [v for v in CEM_VARIANTS if any(v in vs for vs in by_run.values())]
    variants += sorted({v for vs in by_run.values() for v in vs} - set(variants))
    commands = sorted({r["command"] for r in f.values()})
    lines = ["#### CEM at test time: the same checkpoint with and without it (`benchmarks/results/cem_probe.json`)", "",
             "Each run's final checkpoint acts on the 20 held-out test scenes with the actor's action alone and with "
             "actor + CEM on the critic (the paper's test-time rule; CEM as samples/elites/initial sigma/pick: the "
             "default 64/6/0.1, `best` returning the top-scoring candidate; `elite mean` the final elite mean; "
             "`wide` 256/10/0.3; `wider` 256/12/0.4; `on the heads' mean`: CEM climbs the heads' mean Q, no pessimism). Each CEM cell: success, then in brackets the reward the run learnt from (its "
             "classifier's score, or the predicate for `success` runs) and on how many scenes CEM's action earned "
             "more / less of it than the actor's (by more than 0.01), and how much CEM raised the critic's "
             "estimate (Q: the heads' mean Q minus the action cost; objective, for probes run since it was recorded: "
             "what CEM climbs, mean - std of the heads minus the cost, `DDPGCEM.objective`). *Steps up* (probes run "
             "since session 26): the share of 16 random steps of 0.01 of each half range from the actor's action, "
             "goal / forces, that raise that objective; 0.00 means the actor sits on a peak of the critic that CEM "
             "started at it cannot leave. Runs are named by "
             "their directories: `video_s1` is seed 1 of the stage-1 table's `video_acost0` row (the plain `video` "
             "row before the action cost joined the defaults), the `video_acost_s*` directories are the `video_p` row "
             "(p in both stages, the defaults of sessions 14-25), the `video_plog_s*` directories today's `video` "
             "row, and `*_cls80_grip_u2*` are the runs of its `goal_only_acost0` / `video_acost0` rows "
             "from before those were the defaults. Commands:", ""]
    lines += [f"    {c}" for c in commands] + [""]
    lines += ["| task | run | actor: success (reward) | " + " | ".join(CEM_VARIANTS.get(v, v) for v in variants) + " |",
              "|---|---|---|" + "---|" * len(variants)]

    def order(item):
        r = next(iter(item[1].values()))
        return (r["reward"] != "video", not r["goal_only"], Path(r["run"]).name.split("_", 1)[1], r["task"])

    for run, vs in sorted(by_run.items(), key=order):
        r0 = next(iter(vs.values()))
        cells = []
        for v in variants:
            r = vs.get(v)
            cells.append("" if r is None else
                         f"{fmt(r['success_cem'])} ({fmt(r['reward_cem'], 3)}; {r['scenes_cem_ahead']}/"
                         f"{r['scenes_cem_behind']}; Q {r['critic_gain']:+.3f}"
                         + (f", objective {r['objective_gain']:+.3f}" if "objective_gain" in r else "") + ")")
        peak = next((r["local_peak"] for r in vs.values() if "local_peak" in r), None)
        steps = ("; steps up " + " / ".join(f"{peak[k]['share_up']:.2f}" for k in ("goal_0.01", "forces_0.01") if k in peak)
                 if peak else "")
        lines.append(f"| {r0['task']} | {Path(run).name.split('_', 1)[1]} | {fmt(r0['success_actor'])} "
                     f"({fmt(r0['reward_actor'], 3)}{steps}) | " + " | ".join(cells) + " |")
    return lines + [""]


def tuning_section(t: dict) -> list[str]:
    lines = ["### Stage 1: the runs that chose the learner's defaults (`benchmarks/results/single_task_tuning.json`)", "",
             t["note"], "", "| task | learner | final success | best | episodes |", "|---|---|---|---|---|"]
    for task, runs in t["runs"].items():
        for name, e in runs.items():
            lines.append(f"| {task} | {name} | {fmt(e['success'])} | {fmt(e['best_success'])} | {e['episodes']} |")
    return lines + [""]


README_SECTIONS = (("env.json", env_section), ("learner_speed.json", learner_speed_section),
                   ("tasks_check.json", tasks_summary_section), ("classifier.json", classifier_section),
                   ("single_task.json", single_headline_section))
DETAIL_SECTIONS = ("## Stage 1: every run", ("single_task.json", single_section),
                   ("single_task_tuning.json", tuning_section),
                   "## What limits stage 1: the probes", ("limits_probe.json", limits_section),
                   ("replay_probe.json", replay_section),
                   ("depth_probe.json", depth_section), ("put_probe.json", put_section),
                   ("hold_probe.json", hold_section),
                   ("transform_probe.json", transform_section), ("cem_probe.json", cem_section),
                   ("fooling_probe.json", fooling_section),
                   "## Classifier variants and demonstrations", ("classifier.json", None),
                   ("demo_yield.json", yield_section),
                   "## Task suite", ("tasks_check.json", tasks_section))
DETAIL_HEAD = ["# concept2robot: every measured figure", "",
               "Written by `python benchmarks/update_readme.py` from `benchmarks/results/*.json`; do not edit by "
               "hand. The headline figures are in the [README](../README.md#measured-figures), what the stage-1 "
               "runs showed in [docs/stage1-findings.md](../docs/stage1-findings.md). All on this project's "
               "2-core CPU machine (no GPU), with the command that produced them.", ""]


def render(sections) -> list[str]:
    """The sections whose JSON exists, in order (``None``: the classifier variants of classifier_*.json)."""
    parts: list[str] = []
    for item in sections:
        if isinstance(item, str):  # a heading of its own (RESULTS.md's groups, and their link anchors)
            parts += [item, ""]
            continue
        name, fn = item
        data = load(name)
        if not data:
            continue
        if fn is not None:
            parts += fn(data)
            continue
        variants = {f.name: json.loads(f.read_text()) for f in sorted(RESULTS.glob("classifier_*.json"))}
        if variants:
            parts += classifier_variants_section({"classifier.json": data, **variants})
    return parts


def main() -> None:
    parts = render(README_SECTIONS)
    readme = ROOT / "README.md"
    text = readme.read_text()
    start, end = "<!-- figures -->", "<!-- /figures -->"
    head, rest = text.split(start, 1)
    _, tail = rest.split(end, 1)
    readme.write_text(head + start + "\n" + "\n".join(parts) + "\n" + end + tail)
    # one level of sub-heading under RESULTS.md's groups (the sections mix ### and ####)
    detail = DETAIL_HEAD + ["### " + line[5:] if line.startswith("#### ") else line for line in render(DETAIL_SECTIONS)]
    # the detail file sits one level down: its links to the results' images are relative to it
    text = "\n".join(detail).replace("](benchmarks/results/", "](results/").replace("](benchmarks/RESULTS.md", "](RESULTS.md")
    (ROOT / "benchmarks" / "RESULTS.md").write_text(text + "\n")
    print(f"README updated with {len(parts)} lines of figures; benchmarks/RESULTS.md with {len(detail)}")


if __name__ == "__main__":
    main()
