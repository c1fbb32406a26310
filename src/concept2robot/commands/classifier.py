"""``c2r classifier train | eval``: the video / image classifiers that define the reward."""
from __future__ import annotations

import argparse
import json
import math
import sys


def _jsonable(obj):
    """Strict JSON: NaN / inf (e.g. the loss of an empty split) become null."""
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


def _arch_choices() -> list[str]:
    from concept2robot.rewards.classifiers import ARCHS

    return sorted(ARCHS)


def _arch_kwargs(args: argparse.Namespace) -> dict:
    """--pool -> the model's keyword arguments (the default, a global max, is left out, as the builtin has it)."""
    if args.pool is None or args.pool == "max":
        return {}
    if args.arch != "compact":
        raise SystemExit(f"--pool is an option of --arch compact, not of {args.arch!r}")
    return {"pool": args.pool}


def _train(args: argparse.Namespace) -> int:
    from concept2robot.rewards.training import train_classifier

    summary = train_classifier(
        args.data,
        arch=args.arch,
        out_ckpt=args.out,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        seed=args.seed,
        device=args.device,
        optimizer=args.optimizer,
        clip_len=args.clip_len,
        size=args.size,
        num_workers=args.workers,
        cache_dir=args.cache_dir,
        video_dir=args.video_dir,
        classes=args.classes,
        tensorboard=not args.no_tensorboard,
        progress=not args.json,
        resume=not args.restart,
        num_threads=args.threads,
        background_weight=args.background_weight,
        init_from=args.init,
        plateau_patience=args.plateau_patience,
        arch_kwargs=_arch_kwargs(args),
        near_miss_weight=args.near_miss_weight,
    )
    if args.json:
        print(json.dumps(_jsonable(summary)))
    else:
        val = summary["val_top1"]
        print(
            f"trained {summary['arch']} for {summary['epochs']} epoch(s) (resumed from {summary['resumed_from']}) "
            f"in {summary['seconds']:.1f} s; train acc {summary['train_acc']:.3f}"
            + (f", validation top-1 {val:.3f}" if val is not None else "")
            + f"; skipped {summary['skipped']} video(s); checkpoint {summary['ckpt']}"
        )
    return 0


def _eval(args: argparse.Namespace) -> int:
    from concept2robot.rewards.training import evaluate_classifier

    result = evaluate_classifier(
        args.data,
        args.ckpt,
        split=args.split,
        batch_size=args.batch_size,
        device=args.device,
        num_workers=args.workers,
        video_dir=args.video_dir,
        confusion_png=args.confusion if args.confusion else True,
    )
    if args.json:
        print(json.dumps(_jsonable(result)))
        return 0
    print(f"{result['arch']} on {result['split']}: {result['clips']} clips ({result['skipped']} skipped)")
    print(f"top-1 {result['top1']:.3f}  top-5 {result['top5']:.3f}  loss {result['loss']:.3f}")
    for label, acc in sorted(result["per_class"].items(), key=lambda kv: kv[1]):
        print(f"  {acc:6.3f}  ({result['per_class_count'][label]:4d})  {label}")
    if result["confusion_png"]:
        print(f"confusion matrix: {result['confusion_png']}")
    return 0


def _export(args: argparse.Namespace) -> int:
    from concept2robot.rewards.training import export_classifier

    dst = export_classifier(args.ckpt, args.out, half=not args.full_precision)
    print(json.dumps({"ckpt": str(dst), "bytes": dst.stat().st_size}) if args.json else f"inference checkpoint {dst} ({dst.stat().st_size / 1e6:.1f} MB)")
    return 0


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("classifier", help="train / evaluate the video classifier (reward)", description=__doc__)
    parser.set_defaults(func=lambda _a: (parser.print_help(sys.stderr), 2)[1])
    sub = parser.add_subparsers(dest="classifier_command", metavar="{train,eval,export}")

    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--data", required=True, help="data set root in the Sth-Sth v2 layout")
    common.add_argument("--video-dir", default=None, help="video folder (default: DATA/videos or DATA/20bn-something-something-v2)")
    common.add_argument("--batch-size", type=int, default=16)
    common.add_argument("--device", default="cpu", help="torch device, e.g. cpu or cuda")
    common.add_argument("--workers", type=int, default=0, help="DataLoader worker processes")
    common.add_argument("--json", action="store_true", help="print one JSON object instead of text")

    tr = sub.add_parser("train", parents=[common], help="train a classifier (resumes from --out if it exists)")
    tr.add_argument("--arch", default="compact", choices=_arch_choices())
    tr.add_argument("--out", required=True, help="checkpoint path (rewritten every epoch)")
    tr.add_argument("--pool", choices=("max", "avg", "ordered"), default=None,
                    help="compact model's pooling over its features: max (default) over time and space, avg, or "
                         "ordered: max over space in 4 stretches of the clip kept in order, so the head sees what "
                         "happens last (with --init from a max-pooled model its head is spread over the stretches)")
    tr.add_argument("--epochs", type=int, default=10)
    tr.add_argument("--lr", type=float, default=None, help="default 1e-3 (adam) / 0.01 (sgd)")
    tr.add_argument("--optimizer", choices=("adam", "sgd"), default="adam")
    tr.add_argument("--seed", type=int, default=0)
    tr.add_argument("--clip-len", type=int, default=None, help="frames per clip (default: the arch's)")
    tr.add_argument("--size", type=int, default=None, help="crop size in pixels (default: the arch's)")
    tr.add_argument("--cache-dir", default=None, help="cache decoded, resized frames here (npz per video)")
    tr.add_argument("--classes", nargs="+", default=None, help="train only on these class ids / templates")
    tr.add_argument("--threads", type=int, default=None, help="torch intra-op threads")
    tr.add_argument("--background-weight", type=float, default=0.0,
                    help="outlier exposure: weight of a loss pulling the classifier's output on the data set's "
                         "'background' clips (`c2r demos generate --background-per-task`) to uniform")
    tr.add_argument("--near-miss-weight", type=float, default=0.0, metavar="W",
                    help="each near miss of the background split (with --background-weight) also pays W x -log(1 - p) "
                         "of the task it spoils, so the reward denies that task its own spoilt motion (e.g. 1.0)")
    tr.add_argument("--init", default=None, metavar="CKPT",
                    help='warm-start from this checkpoint\'s weights (or "builtin"): same arch and clip, fresh optimiser')
    tr.add_argument("--plateau-patience", type=int, default=2, metavar="EPOCHS",
                    help="epochs without a lower validation loss before the learning rate halves (default 2; "
                         "raise it for a small data set, whose validation loss is noisy)")
    tr.add_argument("--no-tensorboard", action="store_true")
    tr.add_argument("--restart", action="store_true", help="ignore an existing checkpoint at --out and overwrite it")
    tr.set_defaults(func=_train)

    ev = sub.add_parser("eval", parents=[common], help="top-1 / top-5 / per-class accuracy and a confusion matrix")
    ev.add_argument("--ckpt", required=True, help='checkpoint path, or "builtin" for the shipped classifier')
    ev.add_argument("--split", default="validation")
    ev.add_argument("--confusion", default=None, help="confusion-matrix PNG path (default: next to the checkpoint)")
    ev.set_defaults(func=_eval)

    ex = sub.add_parser("export", help="an inference-only checkpoint (no optimiser state, float16 weights) to ship")
    ex.add_argument("--ckpt", required=True)
    ex.add_argument("--out", required=True)
    ex.add_argument("--full-precision", action="store_true", help="keep float32 weights")
    ex.add_argument("--json", action="store_true")
    ex.set_defaults(func=_export)
