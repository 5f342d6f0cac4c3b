"""The ``sb3-sc`` command (also ``python -m sb3_sc``): collect, train, evaluate, demo, viz, experiment."""

from sb3_sc.cli.main import build_parser, main

__all__ = ["build_parser", "main"]
