"""Inference of I, mu1 and N2 from measured surface profiles (paper section 6). Placeholder."""


def add_arguments(p):
    p.add_argument("profiles", nargs="+")


def main_infer(args):
    raise NotImplementedError
