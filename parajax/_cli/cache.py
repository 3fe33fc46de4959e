"""JAX's persistent compilation cache for the command line (README, "Compilation cache")."""

from __future__ import annotations

import os

_DONE = False


def cache_dir() -> str:
    return os.environ.get("PARAJAX_CACHE_DIR") or os.path.join(
        os.path.expanduser("~"), ".cache", "parajax", "jax"
    )


def enable_compilation_cache() -> None:
    """Persist XLA compilations across CLI runs; safe to call more than once."""
    global _DONE
    if _DONE:
        return
    import jax

    try:
        os.makedirs(cache_dir(), exist_ok=True)
        jax.config.update("jax_compilation_cache_dir", cache_dir())
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
        jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    except Exception:  # a read-only home must never stop the CLI
        return
    _DONE = True
