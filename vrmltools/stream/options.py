"""The choices of ``split --method`` and ``--coding``, first the default.

Kept apart from :mod:`vrmltools.stream.cull` so the CLI can offer them without loading the
culling core at start-up.
"""

METHODS = ("rd", "paper")
CODINGS = ("quantized", "float64")
