from hhv.cli import main

raise SystemExit(main())
