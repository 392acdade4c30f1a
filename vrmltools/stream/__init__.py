"""The .vas stream file: format, pack/unpack, split and decode."""
