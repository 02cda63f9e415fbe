"""The answers of a box query, shared by the interval program and its case splits."""

__all__ = ["BLOCK", "SAT", "UNKNOWN", "UNSAT"]

#: A box holds no state satisfying the condition / holds one / intervals cannot tell.
UNSAT, SAT, UNKNOWN = 0, 1, 2
#: Leaves handled per vectorised block (bounds the temporary memory).
BLOCK = 4096
