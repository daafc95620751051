from medagv_viz.cli import main

raise SystemExit(main())
