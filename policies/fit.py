"""``safeshield fit-hsmm``: fit (or refit) and cache the HSMM of a letter ahead of time."""

from __future__ import annotations

import time

from policies.models import default_cache_dir, get_model, load_demos, load_policy_config


def register(sub) -> None:
    """Add ``safeshield fit-hsmm`` to the CLI."""
    p = sub.add_parser("fit-hsmm", help="fit and cache the HSMM of a letter")
    p.add_argument("--letter", required=True, choices=["S", "M", "C"])
    p.add_argument(
        "--config", default=None, help="policy config (default configs/policy/hsmm_<L>.yaml)"
    )
    p.add_argument("--cache-dir", default=None, help=f"default {default_cache_dir()}")
    p.add_argument("--refit", action="store_true", help="fit again even if cached")
    p.set_defaults(func=_main)


def _main(args) -> int:
    cfg = load_policy_config(args.config or args.letter)
    t0 = time.perf_counter()
    model = get_model(args.letter, cfg, cache_dir=args.cache_dir, refit=args.refit)
    demos = load_demos(cfg)
    print(
        f"HSMM {args.letter}: K={model.n_states}, d_max={model.d_max}, "
        f"log-likelihood {model.log_likelihood_:.1f} over {len(demos)} demonstrations "
        f"({time.perf_counter() - t0:.1f} s, cache {args.cache_dir or default_cache_dir()})"
    )
    return 0
