"""The scenario's tables as the kernels read them: piecewise linear in time or hole depth."""

from drillsim.jit import jit


@jit
def schedule_value(keys, values, lengths, row, x):
    """Row `row` of the tables (keys, values; lengths[row] entries) at x: piecewise linear, a
    repeated key a jump (the later value holds from it on). Rows are indexed in place, not
    taken as views: a view costs two atomic reference counts."""
    length = lengths[row]
    if length == 1 or x <= keys[row, 0]:
        if length > 1 and x == keys[row, 0]:
            i = 0
            while i + 1 < length and keys[row, i + 1] == keys[row, 0]:
                i += 1
            return values[row, i]
        return values[row, 0]
    i = 0
    while i + 1 < length and keys[row, i + 1] <= x:
        i += 1
    if i == length - 1:
        return values[row, i]
    k0 = keys[row, i]
    k1 = keys[row, i + 1]
    return values[row, i] + (values[row, i + 1] - values[row, i]) * (x - k0) / (k1 - k0)
