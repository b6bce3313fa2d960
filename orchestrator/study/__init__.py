"""User studies: trials with people (or modelled participants), from the protocol to the answers (``lvca study``, docs/study.md)."""
