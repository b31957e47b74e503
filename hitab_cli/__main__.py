from hitab_cli.entry import main

main()
