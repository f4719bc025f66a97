"""One base exception for every expected failure (bad input, bad parameters)."""


class ScanmeshError(Exception):
    """An error a user can act on; the CLI prints it as one line and exits 2."""


class InputError(ScanmeshError):
    """The input file or array cannot be used."""


class ParameterError(ScanmeshError):
    """A parameter is outside its meaningful range."""
