name: none
description: no sweep
