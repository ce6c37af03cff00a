"""Rows of ``phoenix-hil validate``: the dissertation's stated numbers, reproduced.

Every module in this package defines ``rows() -> list[Row]``; each row computes its
value from the library at call time (never a typed-in result). See :class:`hil.validate.Row`.
"""
