"""`c2r tasks list | check | gallery`: the task suite, its oracles and its random baselines."""
from __future__ import annotations

import json
import time

import numpy as np


def register(sub) -> None:
    p = sub.add_parser("tasks", help="the task suite: list, check oracles, gallery")
    tsub = p.add_subparsers(dest="tasks_command", metavar="SUBCOMMAND")
    ls = tsub.add_parser("list", help="id, template, family, objects, success predicate")
    ls.add_argument("--json", action="store_true")
    ls.set_defaults(func=cmd_list)
    ck = tsub.add_parser("check", help="success of the oracle, random actions and the mirror partner's oracle")
    ck.add_argument("--task", nargs="*", default=None, help="task ids (default: all)")
    ck.add_argument("--episodes", type=int, default=100)
    ck.add_argument("--seed", type=int, default=0, help="first reset seed")
    ck.add_argument("--workers", type=int, default=2)
    ck.add_argument("--json", action="store_true")
    ck.add_argument("--out", default=None, help="also write the JSON table to this file")
    ck.add_argument("--merge", action="store_true",
                    help="merge the measured rows into an existing --out table (rows of the same tasks are replaced; "
                         "each merged row records its command) instead of overwriting it")
    ck.set_defaults(func=cmd_check)
    ga = tsub.add_parser("gallery", help="contact sheet of initial scenes, one tile per task")
    ga.add_argument("--out", required=True)
    ga.add_argument("--seed", type=int, default=0)
    ga.set_defaults(func=cmd_gallery)
    pl = tsub.add_parser("play", help="run one task's oracle (or random action) and save the video")
    pl.add_argument("--task", required=True)
    pl.add_argument("--seed", type=int, default=0)
    pl.add_argument("--random", action="store_true", help="a uniformly random action instead of the oracle")
    pl.add_argument("--out", default=None, help="video file (.mp4 or .webm)")
    pl.add_argument("--gui", action="store_true", help="show PyBullet's GUI window (needs a display)")
    pl.add_argument("--controller", choices=["osc", "ik"], default="osc")
    pl.set_defaults(func=cmd_play)
    p.set_defaults(func=lambda a: (p.print_help(), 0)[1])


def cmd_play(args) -> int:
    from ..envs.pool import random_action
    from ..sim.world import SimConfig, World
    from ..tasks.registry import get_task
    from ..tasks.runtime import TaskInstance

    spec = get_task(args.task)
    world = World(SimConfig(controller=args.controller, gui=args.gui))
    inst = TaskInstance(spec, world)
    scene = inst.reset(args.seed)
    action = random_action(spec.id, args.seed, inst.model) if args.random else inst.oracle(scene)
    record = inst.run(action)
    print(f"task {spec.id} ({spec.template}), seed {args.seed}: success {record.extras['success']}"
          + (f", failed: {record.failure_reason}" if record.failed else ""))
    if args.out:
        from ..demos.video_io import write_video

        write_video(args.out, record.frames, fps=24)
        print(f"wrote {args.out} ({len(record.frames)} frames)")
    world.close()
    return 0


def _selected(ids):
    from ..tasks.registry import all_tasks, get_task

    return [get_task(i) for i in ids] if ids else all_tasks()


def cmd_list(args) -> int:
    from ..tasks.registry import all_tasks

    rows = [{"id": t.id, "template": t.template, "family": t.family, "objects": list(t.object_names),
             "success": t.success_text, "reference_success": t.reference_text or None,
             "partner": t.partner, "env_id": t.env_id} for t in all_tasks()]
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        for r in rows:
            print(f"{r['id']:>4}  {r['family']:<15} {r['template']:<70} {','.join(r['objects'])}")
            print(f"      success: {r['success']}")
            if r["reference_success"]:
                print(f"      reference implementation's predicate: {r['reference_success']}")
    return 0


def check_tasks(specs, episodes: int, seed: int, workers: int, progress: bool = True) -> list[dict]:
    """Oracle / random / partner success rates per task (the numbers of `c2r tasks check`)."""
    from tqdm import tqdm

    from ..envs.pool import EpisodePool, Job

    jobs = []
    for spec in specs:
        for s in range(seed, seed + episodes):
            jobs.append(Job(spec.id, s, "oracle", keep_frames=False))
            jobs.append(Job(spec.id, s, "random", keep_frames=False))
            if spec.partner is not None:
                jobs.append(Job(spec.partner, s, "oracle", judge=(spec.id,), keep_frames=False))
    counts = {spec.id: {"oracle": 0, "random": 0, "partner": 0, "failed_random": 0} for spec in specs}
    t0 = time.perf_counter()
    with EpisodePool(workers=workers, render_every=0) as pool:
        for res in tqdm(pool.map(jobs, chunksize=4), total=len(jobs), disable=not progress, unit="ep",
                        desc="tasks check"):
            job = res.job
            if job.judge:
                counts[job.judge[0]]["partner"] += res.judged[job.judge[0]]
            elif job.action == "oracle":
                counts[job.task]["oracle"] += res.success
            else:
                counts[job.task]["random"] += res.success
                counts[job.task]["failed_random"] += res.record.failed
    elapsed = time.perf_counter() - t0
    rows = []
    for spec in specs:
        c = counts[spec.id]
        rows.append({
            "task": spec.id, "template": spec.template, "episodes": episodes,
            "oracle_success": c["oracle"] / episodes, "random_success": c["random"] / episodes,
            "partner": spec.partner,
            "partner_success": None if spec.partner is None else c["partner"] / episodes,
            "random_blowups": c["failed_random"] / episodes, "random_note": spec.random_note,
        })
    rows_meta = {"seconds": elapsed, "workers": workers}
    for r in rows:
        r["_meta"] = rows_meta
    return rows


def cmd_check(args) -> int:
    specs = _selected(args.task)
    rows = check_tasks(specs, args.episodes, args.seed, args.workers, progress=not args.json)
    meta = rows[0].pop("_meta") if rows else {}
    for r in rows[1:]:
        r.pop("_meta", None)
    if args.out:
        command = "c2r tasks check " + " ".join(
            f"--{k} {v}" for k, v in (("episodes", args.episodes), ("seed", args.seed), ("workers", args.workers)))
        if args.task:
            command = command.replace("check ", f"check --task {' '.join(str(r['task']) for r in rows)} ", 1)
        table = {"command": command, **meta, "tasks": rows}
        if args.merge:
            table = merge_rows(args.out, rows, command)
        with open(args.out, "w") as fh:
            json.dump(table, fh, indent=1)
    if args.json:
        print(json.dumps(rows, indent=1))
    else:
        print(f"{'task':>5} {'oracle':>7} {'random':>7} {'partner':>8}  template")
        for r in rows:
            part = "-" if r["partner_success"] is None else f"{r['partner_success']:.2f}"
            print(f"{r['task']:>5} {r['oracle_success']:>7.2f} {r['random_success']:>7.2f} {part:>8}  {r['template']}")
        print(f"{len(rows)} tasks x {args.episodes} episodes in {meta.get('seconds', 0):.0f} s")
    bad = [r["task"] for r in rows if r["oracle_success"] < 0.9]
    return 0 if not bad else 1


def merge_rows(path: str, rows: list[dict], command: str) -> dict:
    """The table in ``path`` with ``rows`` merged in (same task: replaced), sorted by task id.

    Why: re-measuring a few tasks should not re-run (or drop) the whole suite; each merged row
    keeps the command that measured it, so the table stays reproducible.
    """
    try:
        with open(path) as fh:
            table = json.load(fh)
    except FileNotFoundError:
        return {"command": command, "tasks": rows}
    new = {r["task"]: {**r, "command": command} for r in rows}
    kept = [r for r in table.get("tasks", []) if r["task"] not in new]
    table["tasks"] = sorted(kept + list(new.values()), key=lambda r: r["task"])
    return table


def cmd_gallery(args) -> int:
    import imageio.v2 as imageio

    from ..sim.world import World
    from ..tasks.runtime import TaskInstance

    specs = _selected(None)
    world = World()
    tiles = []
    for spec in specs:
        inst = TaskInstance(spec, world)
        inst.reset(args.seed)
        tiles.append(_label_tile(world.render(), str(spec.id)))
    cols = 8
    h, w = tiles[0].shape[:2]
    rows = (len(tiles) + cols - 1) // cols
    sheet = np.full((rows * (h + 2), cols * (w + 2), 3), 255, np.uint8)
    for i, tile in enumerate(tiles):
        r, c = divmod(i, cols)
        sheet[r * (h + 2):r * (h + 2) + h, c * (w + 2):c * (w + 2) + w] = tile
    imageio.imwrite(args.out, sheet)
    print(f"wrote {args.out}: {len(tiles)} tasks")
    return 0


def _label_tile(img: np.ndarray, text: str) -> np.ndarray:
    """Stamp the task id in the corner with a tiny built-in digit font (no font files needed)."""
    glyphs = {"0": "111101101101111", "1": "010110010010111", "2": "111001111100111", "3": "111001111001111",
              "4": "101101111001001", "5": "111100111001111", "6": "111100111101111", "7": "111001001001001",
              "8": "111101111101111", "9": "111101111001111"}
    out = img.copy()
    x = 2
    out[1:13, 1:2 + 4 * len(text) * 2] = 0
    for ch in text:
        bits = np.array([int(b) for b in glyphs[ch]]).reshape(5, 3).astype(bool)
        big = np.kron(bits, np.ones((2, 2), bool))
        out[2:12, x:x + 6][big] = 255
        x += 8
    return out
