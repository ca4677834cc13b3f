"""`python -m train`: the command line of `train.cli`."""

if __name__ == "__main__":
    import sys

    from tasks.runtime import prepare_process

    prepare_process()
    from train.cli import main

    sys.exit(main())
