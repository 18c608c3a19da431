"""The roles of a walker against another in a crossing (`anticipation.passing_roles`): the one
who passes first, the one who gives way, or neither. Held apart so that the compiled pass over
the pairs (`anticipation_compiled`) reads them without importing `anticipation`, which imports
it in turn."""

FIRST, NONE, SECOND = -1, 0, 1
