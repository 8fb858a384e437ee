# The trace recorder, format and replayer arrive with the traces issue; nothing is built here yet.
