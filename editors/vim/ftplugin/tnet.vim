" Vim filetype plugin for .tnet files (thinknet-dsl task knowledge)

if exists('b:did_ftplugin')
  finish
endif
let b:did_ftplugin = 1

setlocal commentstring=//\ %s
setlocal comments=:///,://
setlocal formatoptions-=t formatoptions+=croql
setlocal expandtab shiftwidth=2 softtabstop=2
setlocal suffixesadd=.tnet

" gq formats with `tnetc fmt`; :make checks the file with `tnetc check` into the quickfix list
setlocal formatexpr=tnet#format()
let &l:makeprg = tnet#tnetc() . ' check --format concise %'
setlocal errorformat=%f:%l:%c:\ %m,%-G%.%#

let b:undo_ftplugin = 'setlocal commentstring< comments< formatoptions< expandtab< shiftwidth< softtabstop<'
      \ . ' suffixesadd< formatexpr< makeprg< errorformat<'
