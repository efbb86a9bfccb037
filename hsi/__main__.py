from hsi.cli import main

main()
