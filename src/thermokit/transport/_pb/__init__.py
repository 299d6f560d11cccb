"""Generated protobuf code of the node protocol (``proto/thermokit/node/v1/*.proto``).

Do not edit the ``*_pb2.py`` / ``*_pb2.pyi`` files: regenerate them with
``python proto/generate.py`` (``docs/protocol.md``).
"""
