"""Policies from outside this package: the openpi websocket protocol (client and server) and
in-process ``py:MODULE:FACTORY`` plug-ins.

* :mod:`~dill_cli.remote.protocol` — observation keys, the action-chunk convention, msgpack-numpy
  serialisation (never pickle) and the validation of metadata, observations and responses;
* :mod:`~dill_cli.remote.client` — :class:`RemoteChunkPolicy`, a ``ChunkPolicy`` over a websocket
  with connect and response timeouts (``dill evaluate --policy ws://HOST:PORT``);
* :mod:`~dill_cli.remote.server` — any ``ChunkPolicy`` served over the protocol (``dill serve``);
* :mod:`~dill_cli.remote.plugin` — ``py:MODULE:FACTORY`` loading (``dill evaluate --policy py:...``).

This package imports neither simulators nor models (a checkpoint is loaded through
``dill_cli.inference`` only when ``dill serve`` is asked to serve one).
"""
