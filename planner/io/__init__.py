"""Files: the ``.pomdp`` format (``lexer``, ``entries``, ``pomdp_reader``, ``pomdp_writer``)
and policy files (``policy_file``: ``.alpha`` and SARSOP ``.policy``).

Imports only :mod:`planner.core`.
"""
