"""Sharded verification and sweeps on a Ray cluster.

:func:`verify` splits an all-regions verification of a polynomial (NCubeV) property into
``num_shards`` parts (``dlguard verify --shard K/N``: the engine's input groups ``K`` modulo
``N``, fixed by the network, the property and the settings), runs each as a Ray task calling the
package's binding (the GIL released while it runs), and merges them in the driver
(:func:`dlguard.merge`): the verdict and the regions one process finds, regions in canonical
order. :func:`sweep` runs many independent :func:`dlguard.verify` requests (e.g. the networks of
a training sweep over seeds) as Ray tasks and returns their answers in request order.

Ray is optional: ``import dlguard`` never imports it, and this module raises an ``ImportError``
saying how to install it only when a function is called. A Ray cluster is the caller's: these
functions use the one ``ray.init`` connected to (or, if none, ``ray.init(address=address)``).
Workers must see the files: paths are made absolute, and on a multi-machine cluster they must
exist at the same place on every node (a shared file system, or the repository in the image).
"""

from __future__ import annotations

import os
from typing import Any, Mapping, Optional, Sequence, Union

from . import _answer, _dlguard, _settings_text

__all__ = ["verify", "sweep"]

_Path = Union[str, "os.PathLike[str]"]


def _ray():
    try:
        import ray  # noqa: PLC0415 (optional dependency)
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "dlguard.ray needs Ray: pip install 'ray>=2.9' (or run the shards with "
            "`dlguard verify --shard K/N` and `dlguard merge`, docs/cluster.md)"
        ) from e
    return ray


def _connect(ray, address: Optional[str]) -> None:
    if not ray.is_initialized():
        ray.init(address=address, include_dashboard=False, log_to_driver=False)


def _abs(p: Optional[_Path]) -> Optional[str]:
    return None if p is None else os.path.abspath(os.fspath(p))


def _part(args: dict, shard: str) -> tuple:
    """One shard in a Ray worker: the binding's raw answer (JSON text, regions text, code)."""
    return _dlguard.verify(**args, shard=shard)


def verify(
    net: _Path,
    spec: _Path,
    fixed: Optional[_Path] = None,
    mapping: Optional[_Path] = None,
    num_shards: int = 2,
    *,
    timeout: float = 3600.0,
    threads: int = 1,
    scores: bool = False,
    setting: Union[str, Mapping[str, Any], None] = None,
    smt_timeout: float = 10.0,
    max_gap: float = 0.02,
    no_smt: bool = False,
    num_cpus: float = 1,
    address: Optional[str] = None,
) -> dict:
    """All-regions verification of ``net`` against the NCubeV property (``spec``, ``fixed``,
    ``mapping``), split into ``num_shards`` Ray tasks and merged.

    Returns what :func:`dlguard.verify` returns for the unsharded run (``all_regions=True``):
    the merged JSON (with ``shards``: each part's time), ``exit_code`` and ``region_list``
    (canonical order). ``threads`` is per task and ``num_cpus`` the CPUs Ray reserves for each;
    ``timeout`` bounds each part (a part cut by it makes the verdict ``unknown``, never
    ``safe``). A task that fails raises its error.
    """
    n = int(num_shards)
    if n < 1:
        raise ValueError(f"num_shards {num_shards}: need at least 1")
    if mapping is None:
        raise ValueError("--mapping is required with --spec/--spec-kyx")
    ray = _ray()
    _connect(ray, address)
    args = dict(
        net=_abs(net),
        spec=_abs(spec),
        fixed=_abs(fixed),
        mapping=_abs(mapping),
        all_regions=True,
        timeout=float(timeout),
        threads=int(threads),
        scores=bool(scores),
        setting=_settings_text(setting),
        smt_timeout=float(smt_timeout),
        max_gap=float(max_gap),
        no_smt=bool(no_smt),
    )
    task = ray.remote(num_cpus=num_cpus, max_retries=0)(_part)
    answers = ray.get([task.remote(args, f"{k}/{n}") for k in range(n)])
    text, regions, code = _dlguard.merge([(a[0], a[1]) for a in answers])
    return _answer(text, regions, code)


def _request(kwargs: dict) -> dict:
    from . import verify as _verify  # noqa: PLC0415 (in the worker)

    return _verify(**kwargs)


def sweep(
    requests: Sequence[Mapping[str, Any]],
    *,
    num_cpus: float = 1,
    address: Optional[str] = None,
) -> list:
    """Runs independent :func:`dlguard.verify` requests as Ray tasks (each a dict of its keyword
    arguments, e.g. ``{"net": f"nets/seed{s}.onnx", "spec": ..., "fixed": ..., "mapping": ...,
    "all_regions": True}``) and returns their answers in request order. Paths are made absolute
    before they travel.
    """
    ray = _ray()
    _connect(ray, address)
    paths = ("net", "vnnlib", "spec", "fixed", "mapping")
    reqs = []
    for r in requests:
        r = dict(r)
        for k in paths:
            if r.get(k) is not None:
                r[k] = _abs(r[k])
        reqs.append(r)
    task = ray.remote(num_cpus=num_cpus, max_retries=0)(_request)
    return ray.get([task.remote(r) for r in reqs])
