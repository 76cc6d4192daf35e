"""``python -m parce_bench [overrides]`` — see README.md."""

from parce_bench.app import main

if __name__ == "__main__":
    main()
