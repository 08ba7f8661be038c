" .tnet files are thinknet-dsl task knowledge
autocmd BufRead,BufNewFile *.tnet setfiletype tnet
