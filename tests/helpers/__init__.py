"""Helpers shared by the tests: ``launch`` (``glovebox launch`` in a subprocess, waits on conditions),
``fake_node`` (a node's logic in-process, without a router) and ``protobuf_schema`` (Foxglove messages
decoded with the schema their channel carries)."""
