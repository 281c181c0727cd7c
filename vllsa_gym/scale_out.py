"""Scale-out: run one function over many items on a local Ray, a Ray cluster, or in this process.

Shared by ``vllsa optimal grid`` (trajectory-optimisation grid points) and
``vllsa train --seeds/--sweep`` (one training per seed and sweep point):
:func:`ray_mapper` starts or joins a Ray and returns a ``mapper(fn, items)``
that runs each call as a Ray task, results in the order of the items.
"""

from __future__ import annotations

import functools
import os
import socket
from typing import Callable, Iterable, Optional
from urllib.parse import urlsplit

Mapper = Callable[[Callable, Iterable], Iterable]


def check_workers(workers) -> int:
    """``workers`` if it is an integer ≥ 1.

    Raises:
        ValueError: naming the value otherwise.
    """
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ValueError(f"workers = {workers!r}; valid: an integer >= 1")
    return workers


RAY_LOCAL = "local"
"""The ``ray_mapper`` address that starts a new Ray on this machine (Ray's own name for it)."""
RAY_AUTO = "auto"
"""The ``ray_mapper`` address of the Ray that Ray itself finds: $RAY_ADDRESS, else the latest ``ray start --head``."""
RAY_CONNECT_TIMEOUT_S = 5.0
"""Time allowed for a TCP connection to a Ray head before the address counts as unreachable [s]."""
_RAY_ADDRESSES = (f"{RAY_LOCAL!r} (start a Ray on this machine), {RAY_AUTO!r} (the Ray that `ray start --head` "
                  "runs on this machine), 'HOST:PORT' (a head node's GCS, port 6379 by default) or "
                  "'ray://HOST:PORT' (Ray Client, port 10001 by default)")


def _ray_head(address: str) -> tuple:
    """(host, port) of the Ray head that ``address`` (:data:`RAY_AUTO`, 'HOST:PORT' or 'ray://HOST:PORT') names.

    Raises:
        ValueError: naming ``address`` when it has no host and port.
        ConnectionError: for :data:`RAY_AUTO` when Ray finds no running instance.
    """
    head = address
    if address == RAY_AUTO:
        from ray._private.services import canonicalize_bootstrap_address_or_die  # Ray's own "auto" lookup

        head = canonicalize_bootstrap_address_or_die(RAY_AUTO)
    parts = urlsplit(head if "://" in head else f"//{head}")
    try:
        host, port = parts.hostname, parts.port
    except ValueError:  # a port that is not a number in [0, 65535]
        host, port = None, None
    if parts.scheme not in ("", "ray") or not host or port is None:
        raise ValueError(f"Ray address {address!r}; valid: {_RAY_ADDRESSES}")
    return host, port


def _check_ray_reachable(address: str) -> None:
    """Open and close a TCP connection to the Ray head that ``address`` names.

    ``ray.init`` retries a head that does not answer for minutes; this turns that into an error at once.

    Raises:
        ValueError: naming ``address`` when it has no host and port.
        ConnectionError: naming ``address`` when no Ray is found or nothing answers within
            :data:`RAY_CONNECT_TIMEOUT_S`.
    """
    try:
        host, port = _ray_head(address)
        socket.create_connection((host, port), timeout=RAY_CONNECT_TIMEOUT_S).close()
    except OSError as err:  # ConnectionError, refused, timed out, unknown host
        raise ConnectionError(f"Ray address {address!r}: no Ray head answers ({err}); start one with "
                              f"`ray start --head`, or use --ray {RAY_LOCAL} for a Ray on this machine") from err


def ray_mapper(address: str = RAY_LOCAL, workers: Optional[int] = None) -> Mapper:
    """A mapper that runs each call of its function as a Ray task; ``mapper.shutdown()`` disconnects.

    ``address`` is :data:`RAY_LOCAL` (start a Ray on this machine with ``workers``
    CPUs, default :func:`default_workers`; ``mapper.shutdown()`` stops it),
    :data:`RAY_AUTO`, ``"HOST:PORT"`` or ``"ray://HOST:PORT"`` (a running Ray,
    which sizes itself: ``workers`` must then be None).  The mapped function
    must be a top-level Python function of an installed module (e.g.
    :func:`vllsa_gym.baselines.trajopt_grid.run_task`,
    :func:`vllsa_gym.agents.seeds.train_task`) and its items picklable; every
    node of a cluster needs vllsa-gym (with the extras the function needs)
    installed to import it.  Results come back in the
    order of the items, each as soon as it and those before it are done.

    Raises:
        ImportError: with the install command when Ray is not installed.
        ValueError: naming ``address`` or ``workers`` when they are not valid.
        ConnectionError: naming ``address`` when no Ray answers there.
    """
    try:
        import ray
    except ImportError as err:
        raise ImportError(
            f"--ray {address}: Ray is not installed; install it with `pip install vllsa-gym[ray]` "
            "(or `pip install ray`), or leave out --ray to run locally"
        ) from err
    if address == RAY_LOCAL:
        cpus = check_workers(default_workers() if workers is None else workers)
        ray.init(address=RAY_LOCAL, num_cpus=cpus, include_dashboard=False)
    elif workers is not None:
        raise ValueError(f"workers = {workers!r} with the Ray at {address!r}; valid: no workers "
                         f"(a running Ray sizes itself), or the address {RAY_LOCAL!r}")
    else:
        _check_ray_reachable(address)
        try:
            ray.init(address=address)
        except ConnectionError as err:
            raise ConnectionError(f"Ray address {address!r}: {err}") from err
    remote = functools.cache(ray.remote)  # one Ray remote function per mapped function

    def mapper(fn, items):
        refs = [remote(fn).remote(item) for item in items]
        return (ray.get(ref) for ref in refs)

    mapper.shutdown = ray.shutdown
    return mapper


def default_workers() -> int:
    """One worker per available CPU core."""
    return max(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1, 1)
