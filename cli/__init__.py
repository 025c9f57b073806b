"""The ``phri`` command line: parse, call one library function, print."""
