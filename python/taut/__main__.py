"""``python3 -m taut sweep SCENE --param PATH=V1,V2 ... --out DIR``: the sweep of ``taut sweep``
(the command line execs this; taut/_sweep.py). A module of its own so that ``-m`` runs no module
the package has imported already, and Dask's spawned workers, which import the main module
again as ``__mp_main__``, run nothing."""
import sys

if __name__ == "__main__":
    if len(sys.argv) < 2 or sys.argv[1] != "sweep":
        sys.stderr.write("taut: error: command line: usage: python3 -m taut sweep SCENE --param PATH=V1,V2,... --out DIR\n")
        sys.exit(2)
    from taut._sweep import main

    sys.exit(main(sys.argv[2:]))
