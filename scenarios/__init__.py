"""The shipped scenarios. In an installed wheel this folder is the package sphcli.bundled
(its TOML files are package data): `sphcli scenarios` lists them."""
