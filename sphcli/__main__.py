from sphcli.cli import main

main()
