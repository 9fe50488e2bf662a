from vdga.cli import main

main()
