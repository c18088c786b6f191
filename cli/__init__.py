"""The ``vlyap`` command line (installed as ``vlyap_taichi.cli``): parse, report, write; no numerics."""
