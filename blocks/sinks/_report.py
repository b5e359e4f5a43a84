import os


def report_at_stop(block, columns) -> None:
    """A report sink's end of run: print its table (unless quiet) and rewrite its CSV
    (when given), also when nothing was seen, so that an older run's file is never left
    as this run's result. `block` has rows(), table(), quiet and csv."""
    rows = block.rows()
    if not block.quiet:
        print(block.table(), flush=True)
    if block.csv:
        os.makedirs(os.path.dirname(os.path.abspath(block.csv)), exist_ok=True)
        with open(block.csv, "w") as handle:
            handle.write(",".join(columns) + "\n")
            for r in rows:
                handle.write(",".join(r[k] if isinstance(r[k], str) else repr(r[k])
                                      for k in columns) + "\n")
