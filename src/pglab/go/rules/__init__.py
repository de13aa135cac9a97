"""The rules of Go: pyspiel helpers, the compiled board, game records and SGF (see ``pglab.go``)."""
